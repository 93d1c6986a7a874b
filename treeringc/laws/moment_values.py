"""Stage 4: the numbers that enter the moment system: disturbance moments and initial-law moments."""
from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Dict, List, Optional, Tuple

import mpmath
import sympy

from .arithmetic import _mp
from .central_moments import central_mixed_moment, disturbance_mean, symbolic_central_mixed_moment
from .distributions import WORKING_DIGITS, Law, NoRunTimeClosedForm, mixed_moment, symbolic_mixed_moment
from ..errors import SpecError
from ..frontend.expr import is_parametric
from ..algebra.lift import LiftedSystem


def law_is_parametric(law: Law) -> bool:
    return any(is_parametric(v) for _, value in law.params
               for v in (value if isinstance(value, tuple) else (value,)))


@dataclass(frozen=True)
class RuntimeMoment:
    """A disturbance moment that depends on parameters: evaluated by the generated code from `value`."""

    name: str
    value: sympy.Expr


@dataclass(frozen=True)
class DisturbanceMoments:
    """E[prod of disturbance atoms], factored over the mutually independent disturbances. `centred` (the
    central coordinates, `centred_moments`): the "pow" atom of a disturbance whose mean is not 0 stands for
    w - E[w], so its moments are the law's central moments, computed from its spread."""

    laws: Tuple[Tuple[str, Law], ...]
    # per disturbance: the positions of its atoms in the disturbance part of a ring monomial
    atoms: Tuple[Tuple[str, Tuple[Tuple[int, str, Fraction], ...]], ...]
    # per disturbance: whether its moments depend on parameters (its law, or a frequency such as sigma*w)
    parametric: Tuple[bool, ...] = ()
    _cache: Dict = field(default_factory=dict, compare=False, repr=False, hash=False)
    # the run-time moments met so far, in the order the completion first needed them
    runtime: List[RuntimeMoment] = field(default_factory=list, compare=False, repr=False, hash=False)
    _runtime_index: Dict = field(default_factory=dict, compare=False, repr=False, hash=False)
    centred: bool = False

    def shifted(self, name: str) -> bool:
        """Whether the pow atom of disturbance `name` stands for w - E[w] (centred, and E[w] is not 0)."""
        return self.centred and disturbance_mean(dict(self.laws)[name]) != 0

    def mean(self, name: str):
        """E[w] of a shifted disturbance: a number (mpf, 50 digits) or an index into `runtime`."""
        law = dict(self.laws)[name]
        value = disturbance_mean(law)
        if not is_parametric(value):
            with mpmath.workdps(WORKING_DIGITS):
                return _mp(value)
        return self._register((name, "mean"), f"E[{name}]", value)

    def _register(self, key, text: str, value: sympy.Expr) -> int:
        found = self._runtime_index.get(key)
        if found is None:
            self.runtime.append(RuntimeMoment(text, value))
            found = self._runtime_index[key] = len(self.runtime) - 1
        return found

    def split_value(self, exponents: Tuple[int, ...]) -> Tuple[mpmath.mpf, Tuple[int, ...]]:
        """E[prod of atoms] as (folded number, indices into `runtime` of the run-time factors); a number 0
        means the moment is structurally 0."""
        key = ("split", exponents)
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        total, runtime = mpmath.mpf(1), []
        for (name, law), (_, positions), parametric in zip(self.laws, self.atoms, self.parametric):
            parts = tuple((kind, freq, exponents[pos]) for pos, kind, freq in positions if exponents[pos])
            if not parts:
                continue
            if parametric:
                factor = self.runtime_factor(name, law, parts)
                if isinstance(factor, int):
                    runtime.append(factor)
                    continue
            else:
                factor = self.single(law, parts)
            if not factor:
                total, runtime = mpmath.mpf(0), []
                break
            total *= factor
        cached = self._cache[key] = (total, tuple(sorted(runtime)))
        return cached

    def runtime_factor(self, name: str, law: Law, parts):
        """The moment of one parametric disturbance: an index into `runtime`, or a number when the closed form
        does not depend on the parameters after all (0 when it vanishes structurally)."""
        key = (name, parts)
        found = self._runtime_index.get(key)
        if found is not None:
            return found
        power, trig = _power_and_trig(parts)
        centred = power and self.shifted(name)
        moment = symbolic_central_mixed_moment if centred else symbolic_mixed_moment
        try:
            value = moment(law, power, trig)
        except NoRunTimeClosedForm as exc:
            raise _refusal(name, law, exc) from None
        if not sympy.sympify(value).free_symbols:    # no parameter nor input left: a number after all
            with mpmath.workdps(WORKING_DIGITS):     # (such as cos(1/2) once the parameters cancel)
                number = _mp(value) if value != 0 else mpmath.mpf(0)
            self._runtime_index[key] = number
            return number
        return self._register(key, self._moment_text(name, parts), value)

    def check_runtime(self, exponents: Tuple[int, ...]) -> None:
        """Raise the SpecError `split_value(exponents)` would raise for a run-time moment without a closed form,
        without computing the central moments. A central moment E[(w - E w)^k cos/sin(f w)...] sums the raw
        moments E[w^j cos/sin(f w)...] for j <= k, and expanding that sum takes seconds at k = 8 (a uniform
        law); the raw moment at j = k is quick and refuses where the central one does (the families refuse
        cos/sin at every power, or above a highest power). Called on every moment before the first is
        computed, a refused spec stops at once, not after the moments it met first."""
        for (name, law), (_, positions), parametric in zip(self.laws, self.atoms, self.parametric):
            parts = tuple((kind, freq, exponents[pos]) for pos, kind, freq in positions if exponents[pos])
            power, trig = _power_and_trig(parts)
            if parametric and power and trig and self.shifted(name) and (name, parts) not in self._runtime_index:
                try:
                    symbolic_mixed_moment(law, power, trig)
                except NoRunTimeClosedForm as exc:
                    raise _refusal(name, law, exc) from None

    def _moment_text(self, name: str, parts) -> str:
        factors = []
        for kind, freq, e in parts:
            if kind == "pow":
                atom = f"({name}-E[{name}])" if self.shifted(name) else name
            else:
                atom = f"{kind}({name})" if freq == 1 else f"{kind}({_freq_text(freq)}*{name})"
            factors.append(atom if e == 1 else f"{atom}^{e}")
        return "E[" + "*".join(factors) + "]"

    def value(self, exponents: Tuple[int, ...]) -> mpmath.mpf:
        cached = self._cache.get(exponents)
        if cached is not None:
            return cached
        total = mpmath.mpf(1)
        for (name, law), (_, positions) in zip(self.laws, self.atoms):
            factor = self.single(law, tuple((kind, freq, exponents[pos]) for pos, kind, freq in positions
                                            if exponents[pos]))
            if not factor:
                total = mpmath.mpf(0)
                break
            total *= factor
        self._cache[exponents] = total
        return total

    def single(self, law: Law, parts) -> mpmath.mpf:
        key = (law.key, parts)
        cached = self._cache.get(key)
        if cached is None:
            power = sum(e for kind, _, e in parts if kind == "pow")
            trig: Dict[Fraction, list] = {}
            for kind, freq, e in parts:
                if kind != "pow":
                    trig.setdefault(freq, [0, 0])[0 if kind == "cos" else 1] += e
            trig = tuple((f, m, n) for f, (m, n) in sorted(trig.items()))
            if power and self.centred and disturbance_mean(law) != 0:
                cached = central_mixed_moment(law, power, trig)
            else:
                cached = mixed_moment(law, power, trig)
            self._cache[key] = cached
        return cached

    def law_of(self, exponents: Tuple[int, ...]) -> Law:
        """The law of the (first) disturbance a moment of disturbance atoms involves."""
        return next(law for (_, law), (_, positions) in zip(self.laws, self.atoms)
                    if any(exponents[pos] for pos, _, _ in positions))

    def name(self, system: LiftedSystem, exponents: Tuple[int, ...]) -> str:
        factors = []
        for atom, e in zip(system.disturbance_atoms, exponents):
            if e:
                text = atom.name
                if atom.kind == "pow" and self.shifted(atom.disturbance):
                    text = f"({text}-E[{text}])"
                factors.append(text if e == 1 else f"{text}^{e}")
        return "E[" + "*".join(factors) + "]"


def disturbance_moments(system: LiftedSystem) -> DisturbanceMoments:
    laws = dict(system.spec.disturbances)
    names = [n for n in system.spec.disturbance_names if any(a.disturbance == n for a in system.disturbance_atoms)]
    atoms = tuple((name, tuple((i, a.kind, a.freq) for i, a in enumerate(system.disturbance_atoms)
                               if a.disturbance == name)) for name in names)
    parametric = tuple(law_is_parametric(laws[name]) or any(not isinstance(freq, Fraction) for _, _, freq in positions)
                       for name, (_, positions) in zip(names, atoms))
    return DisturbanceMoments(tuple((name, laws[name]) for name in names), atoms, parametric)


def centred_moments(moments: DisturbanceMoments) -> DisturbanceMoments:
    """The same disturbances for the central coordinates: pow atoms of laws with a mean stand for w - E[w]."""
    return DisturbanceMoments(moments.laws, moments.atoms, moments.parametric, centred=True)


def _freq_text(freq) -> str:
    text = str(freq).replace("**", "^")
    return f"({text})" if isinstance(freq, sympy.Add) else text


def law_moment(law: Law, kind: str, exponents: Tuple[int, ...]) -> float:
    """E[x^k] of a polynomial state (kind 'poly', exponents (k,)) or E[cos^m sin^n] of an angle."""
    return float(law_moment_mp(law, kind, exponents))


def law_moment_mp(law: Law, kind: str, exponents: Tuple[int, ...]) -> mpmath.mpf:
    """law_moment at the working precision."""
    if kind == "poly":
        return mixed_moment(law, exponents[0])
    m, n = exponents
    return mixed_moment(law, 0, ((Fraction(1), m, n),))


def _power_and_trig(parts):
    """A disturbance's atoms (kind, frequency, exponent) as the power of its pow atom and the
    (frequency, cos exponent, sin exponent) of each frequency, in the order the frequencies first appear."""
    power = sum(e for kind, _, e in parts if kind == "pow")
    trig: Dict[object, list] = {}
    for kind, freq, e in parts:
        if kind != "pow":
            trig.setdefault(freq, [0, 0])[0 if kind == "cos" else 1] += e
    return power, tuple((f, m, n) for f, (m, n) in trig.items())


def _refusal(name: str, law: Law, exc: NoRunTimeClosedForm) -> SpecError:
    return SpecError(law.location, f"{exc.family} law of disturbance '{name}': {exc.reason}, so "
                     f"'{exc.key}' (or the frequency of {name} inside cos/sin) cannot be a run-time "
                     f"coefficient (a parameter or an input) here", "give numbers for this law and a "
                     "constant frequency, or use a family with a closed-form characteristic function "
                     "(normal, gamma, exponential, laplace, discrete)")
