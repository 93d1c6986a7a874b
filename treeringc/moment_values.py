"""Stage 4: the numbers that enter the moment system: disturbance moments and initial-law moments."""
from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Dict, Tuple

import mpmath

from .distributions import Law, mixed_moment
from .lift import LiftedSystem


@dataclass(frozen=True)
class DisturbanceMoments:
    """E[prod of disturbance atoms], factored over the mutually independent disturbances."""

    laws: Tuple[Tuple[str, Law], ...]
    # per disturbance: the positions of its atoms in the disturbance part of a ring monomial
    atoms: Tuple[Tuple[str, Tuple[Tuple[int, str, Fraction], ...]], ...]
    _cache: Dict = field(default_factory=dict, compare=False, repr=False, hash=False)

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
            cached = mixed_moment(law, power, tuple((f, m, n) for f, (m, n) in sorted(trig.items())))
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
                factors.append(atom.name if e == 1 else f"{atom.name}^{e}")
        return "E[" + "*".join(factors) + "]"


def disturbance_moments(system: LiftedSystem) -> DisturbanceMoments:
    laws = dict(system.spec.disturbances)
    names = [n for n in system.spec.disturbance_names if any(a.disturbance == n for a in system.disturbance_atoms)]
    atoms = tuple((name, tuple((i, a.kind, a.freq) for i, a in enumerate(system.disturbance_atoms)
                               if a.disturbance == name)) for name in names)
    return DisturbanceMoments(tuple((name, laws[name]) for name in names), atoms)


def law_moment(law: Law, kind: str, exponents: Tuple[int, ...]) -> mpmath.mpf:
    """E[x^k] of a polynomial state (kind 'poly', exponents (k,)) or E[cos^m sin^n] of an angle."""
    if kind == "poly":
        return mixed_moment(law, exponents[0])
    m, n = exponents
    return mixed_moment(law, 0, ((Fraction(1), m, n),))
