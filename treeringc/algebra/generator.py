"""Stage 5 for continuous time: the moment ODE of a polynomial SDE and its exact step over dt.

For dX = f(X, u) dt + g(X, u) dW (Ito) and a monomial phi of the lifted variables, Ito's formula gives
d E[phi] / dt = E[L phi] with the generator

    L phi = sum_i f_i D_i phi + 1/2 sum_ij (g g^T)_ij D_i D_j phi.

D_i is d/dX_i; for an angle theta, lifted to c = cos(theta) and s = sin(theta), D_theta = -s d/dc + c d/ds,
so D_theta^2 c = -c and the Ito term -1/2 sigma^2 cos(theta) dt (and the cross terms of products of lifted
variables) come out of the same formula, and L maps polynomials to polynomials. Every monomial that E[L phi]
needs joins the basis (the continuous-time TreeRing, with TreeRing's budgets and diagnosis of a growing
chain), giving the linear moment ODE dm/dt = A m + b(u). Its flow over a step of dt with piecewise-constant
inputs is exact: m(t + dt) = Phi m(t) + Gamma b(u), where [[Phi, Gamma], [0, I]] = expm(dt [[A, B], [0, 0]])
and B has one column per input monomial of b. The exponential is taken at compile time (the coefficients
of A dt to 50 digits, the exponential in 240-bit fixed point: Taylor series of A dt / 2^q, then q squarings)
and rounded once to double. When inputs enter A, the exponential depends on them and is applied at run time
(ir.RuntimeExponential: Taylor substeps of the augmented operator, spelled by every printer).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Tuple

import mpmath

from .. import budget as time_budget
from ..errors import NoClosureError, SpecError
from .lift import LiftedSDE
from .closure import sde_growth_witness
from .treering import (CANCELLATION, Budget, Completion, Term, _check_budget, _evaluate, _graded, _growing_chain,
                       _request_location, moment_name, requested_basis)

PRECISION_DIGITS = 50
GROWTH_HINT = ("a drift of degree above 1, or a diffusion of degree above 1 in the states, raises the degree of "
               "every moment that contains them")


@dataclass(frozen=True)
class MomentODE:
    """dm_k/dt = sum of terms: coefficient * input atoms^input_powers * m[factors] (factors () is the 1); the
    powers are those of the input atoms, then of the parameter atoms (LiftedSystem.parameter_atoms)."""

    basis: Tuple[Tuple[int, ...], ...]
    parents: Tuple[int, ...]
    rhs: Tuple[Tuple[Term, ...], ...]
    blame: Tuple[Tuple[Tuple[Tuple[int, ...], Tuple[int, ...]], object], ...]   # term key -> spec location


class _Generator:
    """L applied to ring elements of the lifted SDE."""

    def __init__(self, sde: LiftedSDE):
        system = sde.lifted
        self.sde, self.system = sde, system
        gens = system.ring.gens
        self.n_vars = len(system.variables)
        self.n_inputs = len(system.input_atoms)
        self.derivations = []          # per declared state: (kind, generator indices)
        for name in system.spec.state_names:
            indices = [k for k, v in enumerate(system.variables) if v.state == name]
            self.derivations.append(indices)
        self.gens = gens
        states = system.spec.states
        # (g g^T)_ij and where each part comes from, only the nonzero entries
        self.drift = [(i, f, states[i].drift.location) for i, f in enumerate(sde.drift) if f]
        self.covariance = []
        for i in range(len(states)):
            for j in range(i, len(states)):
                q = sum((a * b for a, b in zip(sde.diffusion[i], sde.diffusion[j])), system.ring.zero)
                if q:
                    location = states[i].diffusion[0][1].location if states[i].diffusion else states[i].name_location
                    self.covariance.append((i, j, q if i == j else 2 * q, location))

    def derivative(self, i: int, p):
        indices = self.derivations[i]
        if len(indices) == 1:
            return p.diff(self.gens[indices[0]])
        c, s = (self.gens[k] for k in indices)
        return c * p.diff(s) - s * p.diff(c)

    def parts(self, monomial) -> List[Tuple[object, object]]:
        """(location, polynomial) whose sum is L monomial."""
        phi = self.system.ring({monomial + (0,) * (self.system.ring.ngens - self.n_vars): 1})
        first = {}
        out = []
        for i, f, location in self.drift:
            first[i] = self.derivative(i, phi)
            if first[i]:
                out.append((location, f * first[i]))
        for i, j, q, location in self.covariance:
            d_i = first[i] if i in first else self.derivative(i, phi)
            second = self.derivative(j, d_i)
            if second:
                out.append((location, q * second / 2))
        return out


def moment_ode(sde: LiftedSDE, budget: Budget = Budget(),
               progress: Optional[Callable[[int, int], None]] = None) -> MomentODE:
    system = sde.lifted
    generator = _Generator(sde)
    n_vars, n_inputs = generator.n_vars, generator.n_inputs
    with mpmath.workdps(PRECISION_DIGITS):
        constants = [mpmath.mpf(_evaluate(atom.value)) for atom in system.constant_atoms]
    constant_end = n_vars + n_inputs + len(constants)
    started = time_budget.started() or time.monotonic()
    basis, index, parents = requested_basis(system)
    degree = max((sum(b) for b in basis), default=0)
    zero = (0,) * n_vars
    rhs: List[Tuple[Term, ...]] = []
    blame: Dict[tuple, object] = {}
    position = 0
    with mpmath.workdps(PRECISION_DIGITS):
        while position < len(basis):
            folded: Dict[tuple, List] = {}
            time_budget.check(f"deriving the moment ODE of {moment_name(basis[position], system.names)}",
                         _request_location(system, basis, parents, position))
            for location, part in generator.parts(basis[position]):
                for monomial, coefficient in part.items():
                    value = mpmath.mpf(int(coefficient.numerator)) / int(coefficient.denominator)
                    for c, e in zip(constants, monomial[n_vars + n_inputs:constant_end]):
                        if e:
                            value *= c ** e
                    # the input atoms' powers, then the parameter atoms' (as TreeRing's terms carry them)
                    key = (tuple(monomial[n_vars:n_vars + n_inputs]) + tuple(monomial[constant_end:]),
                           tuple(monomial[:n_vars]))
                    slot = folded.setdefault(key, [mpmath.mpf(0), mpmath.mpf(0)])
                    slot[0] += value
                    slot[1] += abs(value)
                    blame.setdefault(key, location)
            kept = [(key, v) for key, (v, magnitude) in folded.items() if abs(v) > magnitude * CANCELLATION]
            for state in sorted({state for (_, state), _ in kept if state != zero and state not in index},
                                key=_graded):
                index[state] = len(basis)
                basis.append(state)
                parents.append(position)
                degree = max(degree, sum(state))
            terms = [Term(v, inputs, () if state == zero else (index[state],)) for (inputs, state), v in kept]
            terms.sort(key=lambda t: (t.input_powers, t.factors))
            rhs.append(tuple(terms))
            position += 1
            if progress is not None:
                progress(position, len(basis))
            _check_budget(system, basis, parents, budget, started, degree, GROWTH_HINT,
                          witness=lambda reason: _explain_sde_growth(sde, basis, parents, reason))
    return MomentODE(tuple(basis), tuple(parents), tuple(rhs), tuple(blame.items()))


def inputs_in_matrix(sde: LiftedSDE, ode: MomentODE) -> bool:
    """Whether an input or a parameter multiplies a moment in the moment ODE (A depends on u or p)."""
    return bool(matrix_reads(sde, ode))


def matrix_reads(sde: LiftedSDE, ode: MomentODE) -> Tuple[str, ...]:
    """What the moment ODE's matrix A depends on: "inputs", "parameters", both (in that order) or neither."""
    n_inputs = len(sde.lifted.input_atoms)
    powers = [term.input_powers for terms in ode.rhs for term in terms if term.factors]
    return tuple(name for name, part in (("inputs", slice(0, n_inputs)), ("parameters", slice(n_inputs, None)))
                 if any(any(p[part]) for p in powers))


def exact_step(sde: LiftedSDE, ode: MomentODE, dt) -> Completion:
    """The flow of the moment ODE over dt (inputs held constant), as a linear update m' = Phi m + Gamma b(u)."""
    system = sde.lifted
    n = len(ode.basis)
    no_inputs = (0,) * (len(system.input_atoms) + len(system.parameter_atoms))
    columns: Dict[Tuple[int, ...], int] = {}
    if inputs_in_matrix(sde, ode):
        raise ValueError("inputs inside A: the step is a run-time exponential (ir.runtime_exponential)")
    for k, terms in enumerate(ode.rhs):
        for term in terms:
            if not term.factors:
                columns.setdefault(term.input_powers, len(columns))
    order = sorted(columns)
    columns = {powers: n + c for c, powers in enumerate(order)}
    size = n + len(columns)
    with mpmath.workdps(PRECISION_DIGITS + 10):
        step = mpmath.mpf(_evaluate(dt))
        entries: Dict[Tuple[int, int], mpmath.mpf] = {}
        reach = [[False] * size for _ in range(size)]
        for k, terms in enumerate(ode.rhs):
            reach[k][k] = True
            for term in terms:
                j = term.factors[0] if term.factors else columns[term.input_powers]
                entries[k, j] = entries.get((k, j), mpmath.mpf(0)) + term.coefficient * step
                reach[k][j] = True
        for j in range(n, size):
            reach[j][j] = True
        exponential = _expm(entries, size, system.spec.time.location)
        reach = _closure(reach)
    with mpmath.workdps(PRECISION_DIGITS):
        scale = mpmath.mpf(2) ** FIXED_BITS
        updates = []
        for k in range(n):
            row = exponential[k]
            terms = [Term(mpmath.mpf(int(row[j])) / scale, no_inputs, (j,)) for j in range(n)
                     if reach[k][j] and row[j]]
            terms += [Term(mpmath.mpf(int(row[columns[p]])) / scale, p, ()) for p in order
                      if reach[k][columns[p]] and row[columns[p]]]
            terms.sort(key=lambda t: (t.input_powers, t.factors))
            updates.append(tuple(terms))
    return Completion("unreduced", ode.basis, ode.parents, tuple(updates), ())


# The compile-time exponential works on integers scaled by 2^FIXED_BITS (about 72 digits): exact integer
# products in C instead of mpf arithmetic in Python, which makes a basis of 100 moments take a second, not
# a minute. Each entry carries an absolute error of a few units of 2^-FIXED_BITS per operation.
FIXED_BITS = 240


def _expm(entries: Dict[Tuple[int, int], object], size: int, location=None):
    """expm of the sparse matrix `entries` as an object array of integers scaled by 2^FIXED_BITS: the Taylor
    series of X / 2^q (infinity norm at most 1/2, summed until a term vanishes at this precision, at most
    ~50 terms), then q squarings. Every product is taken a row at a time, with a budget check between rows:
    one numpy product of two object matrices is a single C call that neither the budget nor a signal handler
    (SIGTERM, Ctrl-C: Python runs them between bytecodes) could interrupt, for minutes at a large basis."""
    import numpy as np

    one = 1 << FIXED_BITS
    norm = max((sum(abs(v) for (i, _), v in entries.items() if i == row) for row in range(size)), default=0)
    q = max(0, int(mpmath.ceil(mpmath.log(norm * 2, 2)))) if norm else 0
    rows: Dict[int, List[Tuple[int, int]]] = {}
    for (i, j), value in sorted(entries.items()):
        fixed = int(mpmath.nint(value * mpmath.mpf(2) ** (FIXED_BITS - q)))
        if fixed:
            rows.setdefault(i, []).append((j, fixed))
    identity = np.zeros((size, size), dtype=object)
    for i in range(size):
        identity[i, i] = one
    total, term = identity.copy(), identity
    k = 0
    what = f"taking the matrix exponential of the {size}x{size} moment ODE"
    while True:
        k += 1
        product = np.zeros((size, size), dtype=object)
        for i, row in rows.items():
            time_budget.check(f"{what} (Taylor term {k})", location)
            accumulated = 0
            for j, value in row:
                accumulated = accumulated + value * term[j]
            product[i] = accumulated
        term = _shift_divide(product, FIXED_BITS, k)
        if not term.any():
            break
        total = total + term
    for squaring in range(q):
        total = _shift_divide(_square(total, f"{what} (squaring {squaring + 1} of {q})", location), FIXED_BITS, 1)
    return total


def _square(matrix, what: str, location):
    """matrix @ matrix a row at a time (and over the nonzero entries of each row: the flow of a moment ODE is
    block-triangular), checking the budget between rows."""
    import numpy as np

    size = matrix.shape[0]
    product = np.zeros((size, size), dtype=object)
    for i in range(size):
        time_budget.check(what, location)
        accumulated = 0
        for j in np.flatnonzero(matrix[i]):
            accumulated = accumulated + matrix[i, j] * matrix[j]
        product[i] = accumulated
    return product


def _shift_divide(values, bits: int, divisor: int):
    """values / (2^bits * divisor), rounded to nearest (floor would make -1 a fixed point of the series)."""
    import numpy as np

    scale = divisor << bits
    half = scale >> 1
    return np.vectorize(lambda v: (v + half) // scale if v >= 0 else -((half - v) // scale), otypes=[object])(values)


def _closure(reach: List[List[bool]]) -> List[List[bool]]:
    """Which entries of expm(A) can be nonzero: those reachable in the graph of A (the rest are exactly 0)."""
    size = len(reach)
    rows = [{j for j in range(size) if reach[i][j]} for i in range(size)]
    changed = True
    while changed:
        changed = False
        for i in range(size):
            grown = set().union(*(rows[j] for j in rows[i]))
            if len(grown) > len(rows[i]):
                rows[i], changed = grown, True
    return [[j in rows[i] for j in range(size)] for i in range(size)]


def _explain_sde_growth(sde: LiftedSDE, basis, parents, stopped_at: str):
    """At a budget stop: if the drift or diffusion forces the degree up, say so at the drift (or the
    diffusion) that does, as the discrete diagnosis names the update; else None (the stop is the budget's)."""
    witness = sde_growth_witness(sde)
    if witness is None:
        return None
    system = sde.lifted
    i, term = witness
    variable = system.variables[i]
    state = next(s for s in system.spec.states if s.name == variable.state)
    drift_has_it = state.drift is not None and any(
        tuple(m[:len(system.variables)]) == term for m in sde.drift[i].itermonoms())
    where = state.drift if drift_has_it or not state.diffusion else state.diffusion[0][1]
    part = "drift" if where is state.drift else "diffusion"
    shown, _ = _growing_chain(system, basis, parents)
    raise NoClosureError(
        where.location,
        f"the model has no finite moment closure: the {part} of '{variable.name}' contains "
        f"{moment_name(term, system.names)}, which raises the degree of every moment of '{variable.name}' under "
        f"the generator (the basis grows along " + " -> ".join(shown) + f"; stopped at {stopped_at})",
        "exact closure needs a drift of degree at most 1 and a diffusion of degree at most 1 in the states they "
        "feed back into; this model needs an approximate closure, which treeringc does not make")
