"""Stage 5: TreeRing (Algorithm 1 of the paper), iterative, over a sparse polynomial ring.

For each moment alpha of the basis, E[x_{t+1}^alpha] = E[prod_i f_i(x_t, w_t, u_t)^alpha_i]. The product
is built from memoised powers, its disturbance part is replaced by exact disturbance moments, and its state
part is either kept whole (unreduced form) or split into independent factors (reduced form). Every factor not
yet in the basis joins it; the search ends when nothing new appears or a budget is exhausted.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Tuple

import mpmath

from .dependence import Dependence
from .errors import NoClosureError
from .lift import LiftedSystem
from .moment_values import DisturbanceMoments

# A folded coefficient smaller than this fraction of the magnitudes that produced it is a cancellation to 0.
CANCELLATION = mpmath.mpf(10) ** -35


@dataclass(frozen=True)
class Budget:
    max_moments: int = 5000
    max_seconds: float = 300.0
    max_degree: int = 128


@dataclass(frozen=True)
class Term:
    coefficient: mpmath.mpf               # disturbance and constant moments folded in, high precision
    input_powers: Tuple[int, ...]         # exponents of the input atoms (evaluated at run time)
    factors: Tuple[int, ...]              # basis indices whose product is the state part


@dataclass(frozen=True)
class Completion:
    form: str
    basis: Tuple[Tuple[int, ...], ...]
    parents: Tuple[int, ...]              # which moment's update first needed each moment (-1: requested)
    updates: Tuple[Tuple[Term, ...], ...]
    disturbance_moments: Tuple[Tuple[Tuple[int, ...], mpmath.mpf], ...]   # every one used, canonical order


def moment_name(exponents: Tuple[int, ...], names: Tuple[str, ...]) -> str:
    parts = [name if e == 1 else f"{name}^{e}" for name, e in zip(names, exponents) if e]
    return "*".join(parts) if parts else "1"


def _graded(exponents: Tuple[int, ...]):
    return (sum(exponents), tuple(-e for e in exponents))


class _Powers:
    """f^alpha, memoised: f^alpha = f^(alpha - e_i) * f_i, with i the last variable in alpha."""

    def __init__(self, ring, updates, check: Callable[[], None] = lambda: None):
        self.updates = updates
        self.cache = {tuple(0 for _ in updates): ring.one}
        self.check = check    # called after every multiplication: one moment's expansion can be huge

    def __call__(self, alpha: Tuple[int, ...]):
        chain = []
        current = alpha
        while current not in self.cache:
            i = max(k for k, e in enumerate(current) if e)
            chain.append(i)
            current = current[:i] + (current[i] - 1,) + current[i + 1:]
        value = self.cache[current]
        for i in reversed(chain):
            current = current[:i] + (current[i] + 1,) + current[i + 1:]
            value = value * self.updates[i]
            self.cache[current] = value
            self.check()
        return value


def complete(system: LiftedSystem, dependence: Dependence, moments: DisturbanceMoments, form: str,
             budget: Budget = Budget(), progress: Optional[Callable[[int, int], None]] = None) -> Completion:
    n_vars = len(system.variables)
    n_dist = len(system.disturbance_atoms)
    n_inputs = len(system.input_atoms)
    constants = [mpmath.mpf(_evaluate(atom.value)) for atom in system.constant_atoms]
    started = time.monotonic()
    position = 0

    def check_time() -> None:
        if time.monotonic() - started > budget.max_seconds:
            raise NoClosureError(
                _request_location(system, basis, parents, position),
                f"expanding the update of moment {moment_name(basis[position], system.names)} did not finish "
                f"within {budget.max_seconds:g} seconds", "raise the limit with --max-seconds, or lower the "
                "degree of the model (the update is raised to the moment's powers and expanded)")

    powers = _Powers(system.ring, system.updates, check_time)
    factor_cache: Dict[Tuple[int, ...], Tuple[Tuple[int, ...], ...]] = {}
    zero = tuple(0 for _ in range(n_vars))

    def factors_of(state: Tuple[int, ...]):
        if state == zero:
            return ()
        if form == "unreduced":
            return (state,)
        found = factor_cache.get(state)
        if found is None:
            found = factor_cache[state] = dependence.components(state)
        return found

    basis: List[Tuple[int, ...]] = []
    index: Dict[Tuple[int, ...], int] = {}
    parents: List[int] = []
    for request in system.requests:
        if request.exponents not in index:
            index[request.exponents] = len(basis)
            basis.append(request.exponents)
            parents.append(-1)
    updates: List[Tuple[Term, ...]] = []
    used_disturbance: Dict[Tuple[int, ...], mpmath.mpf] = {}
    with mpmath.workdps(50):
        while position < len(basis):
            alpha = basis[position]
            folded: Dict[tuple, List[mpmath.mpf]] = {}
            for count, (monomial, coefficient) in enumerate(powers(alpha).items()):
                if count % 1024 == 1023:
                    check_time()
                w = monomial[n_vars:n_vars + n_dist]
                d = used_disturbance.get(w)
                if d is None:
                    d = used_disturbance[w] = moments.value(w)
                if not d:
                    continue
                value = mpmath.mpf(int(coefficient.numerator)) / int(coefficient.denominator) * d
                for k, e in enumerate(monomial[n_vars + n_dist + n_inputs:]):
                    if e:
                        value *= constants[k] ** e
                key = (monomial[n_vars + n_dist:n_vars + n_dist + n_inputs], factors_of(monomial[:n_vars]))
                slot = folded.get(key)
                if slot is None:
                    folded[key] = [value, abs(value)]
                else:
                    slot[0] += value
                    slot[1] += abs(value)
            new = sorted({f for (_, fs), (v, mag) in folded.items() if abs(v) > mag * CANCELLATION
                          for f in fs if f not in index}, key=_graded)
            for factor in new:
                index[factor] = len(basis)
                basis.append(factor)
                parents.append(position)
            terms = [Term(v, inputs, tuple(sorted(index[f] for f in fs)))
                     for (inputs, fs), (v, mag) in folded.items() if abs(v) > mag * CANCELLATION]
            terms.sort(key=lambda t: (t.input_powers, t.factors))
            updates.append(tuple(terms))
            position += 1
            if progress is not None:
                progress(position, len(basis))
            _check_budget(system, basis, parents, budget, started)
    used = tuple(sorted(((w, v) for w, v in used_disturbance.items() if v and any(w)), key=lambda item: item[0]))
    return Completion(form, tuple(basis), tuple(parents), tuple(updates), used)


def _evaluate(value):
    return value.evalf(60)


def _check_budget(system: LiftedSystem, basis, parents, budget: Budget, started: float) -> None:
    reason = None
    if len(basis) > budget.max_moments:
        reason = (f"more than {budget.max_moments} moments", "raise the limit with --max-moments")
    elif max(sum(b) for b in basis) > budget.max_degree:
        reason = (f"a moment of degree above {budget.max_degree}", "raise the limit with --max-degree")
    elif time.monotonic() - started > budget.max_seconds:
        reason = (f"{budget.max_seconds:g} seconds", "raise the limit with --max-seconds")
    if reason is None:
        return
    deepest = max(range(len(basis)), key=lambda i: (sum(basis[i]), -i))
    chain = [deepest]
    while parents[chain[-1]] >= 0:
        chain.append(parents[chain[-1]])
    chain.reverse()
    names = [moment_name(basis[i], system.names) for i in chain]
    shown = names if len(names) <= 8 else names[:4] + ["..."] + names[-3:]
    location = _request_location(system, basis, parents, chain[0])
    raise NoClosureError(location,
                         f"no finite moment closure found within {reason[0]}: the degree keeps growing along "
                         + " -> ".join(shown),
                         f"{reason[1]}, or change the model: an update of degree above 1 in a state raises "
                         f"the degree of every moment that contains it")


def _request_location(system: LiftedSystem, basis, parents, index: int):
    """Where the spec requested the moment whose completion needed basis[index]."""
    while parents[index] >= 0:
        index = parents[index]
    return next(r.location for r in system.requests if r.exponents == basis[index])
