"""Stage 6: the moment-system IR, the one input of every backend.

Everything here is plain data: names, float coefficients (rounded once, from high precision), index tuples.
Backends never see SymPy rings, laws or the spec's YAML.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import mpmath

from ._version import __version__
from .errors import SpecError
from .lift import LiftedSystem
from .moment_values import DisturbanceMoments, law_moment
from .treering import Completion, moment_name


@dataclass(frozen=True)
class InputAtom:
    """A run-time quantity: an input itself, or cos/sin of a linear phase of inputs."""

    kind: str                                   # "input", "cos" or "sin"
    phase: Tuple[Tuple[int, float], ...]        # (input index, coefficient)
    offset: float
    text: str                                   # for comments and JSON, e.g. "cos(0.1*u_theta)"


@dataclass(frozen=True)
class Term:
    coefficient: float
    input_powers: Tuple[int, ...]
    factors: Tuple[int, ...]


@dataclass(frozen=True)
class InitialState:
    """How one declared state enters the initial moments."""

    name: str
    is_angle: bool
    needed: Tuple[Tuple[int, ...], ...]          # (k,) for E[x^k]; (m, n) for E[cos^m sin^n]
    law: Optional[str]                          # description of the spec's law, None when there is none
    law_values: Optional[Tuple[float, ...]]     # the needed moments under that law


@dataclass(frozen=True)
class MomentSystem:
    name: str
    description: str
    version: str
    source_name: str
    source_sha256: str
    form: str
    declared_states: Tuple[str, ...]
    states: Tuple[str, ...]                      # lifted
    inputs: Tuple[str, ...]
    moments: Tuple[str, ...]
    exponents: Tuple[Tuple[int, ...], ...]
    input_atoms: Tuple[InputAtom, ...]
    updates: Tuple[Tuple[Term, ...], ...]
    disturbance_moments: Tuple[Tuple[str, float], ...]
    initial_states: Tuple[InitialState, ...]
    # per moment: (declared state index, index into that state's `needed`) factors of the initial value
    initial_factors: Tuple[Tuple[Tuple[int, int], ...], ...]
    mean_vars: Tuple[str, ...]
    mean_index: Tuple[int, ...]
    covariance_vars: Tuple[str, ...]
    covariance_mean_index: Tuple[int, ...]
    covariance_index: Tuple[Tuple[int, ...], ...]  # E[p_a p_b]

    @property
    def n_moments(self) -> int:
        return len(self.moments)

    def update_text(self, k: int) -> str:
        """The update of moment k, readable: folded coefficients times run-time atoms times moments."""
        parts = []
        for term in self.updates[k]:
            factors = [repr(term.coefficient)]
            factors += [a.text if p == 1 else f"{a.text}^{p}"
                        for a, p in zip(self.input_atoms, term.input_powers) if p]
            factors += [f"E[{self.moments[i]}]" for i in term.factors]
            parts.append("*".join(factors))
        return " + ".join(parts) if parts else "0"


def build_ir(system: LiftedSystem, completion: Completion, disturbances: DisturbanceMoments) -> MomentSystem:
    spec = system.spec
    names = system.names
    input_atoms = tuple(_input_atom(atom, spec.inputs) for atom in system.input_atoms)
    updates = tuple(_float_terms(terms) for terms in completion.updates)
    initial_states, initial_factors = _initial(system, completion.basis)
    index = {e: i for i, e in enumerate(completion.basis)}

    def unit(*positions):
        e = [0] * len(names)
        for p in positions:
            e[p] += 1
        return index[tuple(e)]

    cov = system.covariance_vars
    return MomentSystem(
        name=spec.name,
        description=spec.description,
        version=__version__,
        source_name=spec.source.display_name,
        source_sha256=spec.source.sha256,
        form=completion.form,
        declared_states=spec.state_names,
        states=names,
        inputs=spec.inputs,
        moments=tuple(moment_name(e, names) for e in completion.basis),
        exponents=completion.basis,
        input_atoms=input_atoms,
        updates=updates,
        disturbance_moments=tuple((disturbances.name(system, w),
                                   _double(v, disturbances.law_of(w), "the disturbance moment " + disturbances.name(system, w)))
                                  for w, v in completion.disturbance_moments),
        initial_states=initial_states,
        initial_factors=initial_factors,
        mean_vars=tuple(names[i] for i in system.mean_vars),
        mean_index=tuple(unit(i) for i in system.mean_vars),
        covariance_vars=tuple(names[i] for i in cov),
        covariance_mean_index=tuple(unit(i) for i in cov),
        covariance_index=tuple(tuple(unit(a, b) for b in cov) for a in cov),
    )


def _double(value, law, what: str) -> float:
    """A law's moment as a double, or an error at the law when no double holds it."""
    result = float(value)
    if not math.isfinite(result):
        raise SpecError(law.location, f"{what} is {mpmath.nstr(mpmath.mpf(value), 3)}, "
                        f"outside the range of a double", "rescale the model (choose units in which its numbers "
                        "are moderate)")
    return result


def _initial_name(state: str, kind: str, key) -> str:
    if kind == "poly":
        return f"the initial moment E[{state}^{key[0]}]"
    return f"the initial moment E[cos({state})^{key[0]}*sin({state})^{key[1]}]"


def _float_terms(terms) -> Tuple[Term, ...]:
    """Each coefficient rounded once to a float (terms that round to 0.0 are dropped)."""
    rounded = []
    for term in terms:
        value = float(term.coefficient)
        if value != 0.0:
            rounded.append(Term(value, term.input_powers, term.factors))
    return tuple(rounded)


def _input_atom(atom, inputs) -> InputAtom:
    phase = tuple((i, float(c)) for i, c in atom.phase)
    offset = float(atom.offset)
    if atom.kind == "input":
        return InputAtom("input", phase, 0.0, inputs[phase[0][0]])
    parts = [inputs[i] if c == 1.0 else f"{c!r}*{inputs[i]}" for i, c in phase]
    if offset:
        parts.append(repr(offset))
    return InputAtom(atom.kind, phase, offset, f"{atom.kind}({' + '.join(parts)})")


def _initial(system: LiftedSystem, basis):
    spec = system.spec
    laws = dict(spec.initial)
    per_state = {name: [] for name in spec.state_names}
    raw_factors = []
    for exponents in basis:
        factors = {}
        for var, e in zip(system.variables, exponents):
            if not e:
                continue
            current = factors.get(var.state, (0, 0) if var.kind != "poly" else (0,))
            if var.kind == "poly":
                current = (e,)
            elif var.kind == "cos":
                current = (e, current[1])
            else:
                current = (current[0], e)
            factors[var.state] = current
        raw_factors.append(factors)
        for state, key in factors.items():
            if key not in per_state[state]:
                per_state[state].append(key)
    states = []
    for name in spec.state_names:
        needed = tuple(sorted(per_state[name]))
        law = laws.get(name)
        kind = "angle" if name in system.angles else "poly"
        values = None
        if law is not None:
            values = tuple(_double(law_moment(law, kind, key), law, _initial_name(name, kind, key)) for key in needed)
        states.append(InitialState(name, name in system.angles, needed, law.describe() if law else None, values))
    position = {name: i for i, name in enumerate(spec.state_names)}
    initial_factors = tuple(
        tuple((position[s], states[position[s]].needed.index(key)) for s, key in
              sorted(f.items(), key=lambda item: position[item[0]]))
        for f in raw_factors)
    return tuple(states), initial_factors
