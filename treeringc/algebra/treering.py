"""Stage 5: TreeRing (Algorithm 1 of the paper), iterative, over a sparse polynomial ring.

For each moment alpha of the basis, E[x_{t+1}^alpha] = E[prod_i f_i(x_t, w_t, u_t)^alpha_i]. The product
is built from memoised powers, its disturbance part is replaced by exact disturbance moments, and its state
part is either kept whole (unreduced form) or split into independent factors (reduced form). Every factor not
yet in the basis joins it; the search ends when nothing new appears or a budget is exhausted.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, replace
from typing import Callable, Dict, List, Optional, Tuple

import mpmath
import sympy
from mpmath import libmp

from .closure import growth_witness
from .expansion import CANCELLATION, _Folder, _Packing, _Powers, _ShapePowers  # noqa: F401 - CANCELLATION re-exported
from .dependence import Dependence
from ..errors import NoClosureError, SpecError
from .lift import LiftedSystem
from ..laws.moment_values import DisturbanceMoments
from ..options import Budget  # noqa: F401 - re-exported


# A test hook, None in use: called as before_each_moment(system, position) before the update of each moment is
# expanded, so that a test can block inside TreeRing and signal a process sure to be mid-completion (a sleep
# long enough for the imports would depend on the machine's speed).
before_each_moment: Optional[Callable[[LiftedSystem, int], None]] = None


@dataclass(frozen=True)
class Term:
    coefficient: mpmath.mpf               # disturbance and constant moments folded in, high precision
    input_powers: Tuple[int, ...]         # exponents of the input atoms, then of the parameter atoms
    factors: Tuple[int, ...]              # basis indices whose product is the state part
    runtime_moments: Tuple[int, ...] = () # indices of the run-time disturbance moments multiplying it


@dataclass(frozen=True)
class Completion:
    form: str
    basis: Tuple[Tuple[int, ...], ...]
    parents: Tuple[int, ...]              # which moment's update first needed each moment (-1: requested)
    updates: Tuple[Tuple[Term, ...], ...]
    disturbance_moments: Tuple[Tuple[Tuple[int, ...], mpmath.mpf], ...]   # every one used, canonical order
    runtime_moments: Tuple[object, ...] = ()   # moment_values.RuntimeMoment, indexed by Term.runtime_moments
    coordinates: str = "raw"              # "central": order-1 entries are means, the others central moments
    # an approximate closure (algebra/approximate.py): (exponents, expression) of each central moment closed
    closed: Tuple[Tuple[Tuple[int, ...], tuple], ...] = ()
    # the derived moments the closed terms read (algebra/derived.py keys): factor index len(basis) + j of a
    # term is derived moment j, computed from the moments before each step (the IR's closure program)
    derived: Tuple[Tuple[int, ...], ...] = ()


def moment_name(exponents: Tuple[int, ...], names: Tuple[str, ...]) -> str:
    parts = [name if e == 1 else f"{name}^{e}" for name, e in zip(names, exponents) if e]
    return "*".join(parts) if parts else "1"


def _graded(exponents: Tuple[int, ...]):
    return (sum(exponents), tuple(-e for e in exponents))


@dataclass(frozen=True)
class Shape:
    """What `complete` expands, and how a ring monomial maps to a moment product.

    The raw form expands prod f_i^alpha_i over the ring [states | disturbances | inputs | constants]. The
    central form (treeringc/central.py) expands the shifted updates over a longer ring and supplies
    `factors`, which maps a monomial to its moment factors (None when it is a structural zero),
    `mean_updates` (used for moments of order 1) and `closure` (the moments that must join the basis with
    a factor)."""

    ring: object
    updates: Tuple[object, ...]
    constants: Tuple[mpmath.mpf, ...]
    constant_end: int = 0                             # constants are monomial[input_end:constant_end]
    factors: Optional[Callable[[tuple], Optional[tuple]]] = None
    mean_updates: Optional[Tuple[object, ...]] = None
    closure: Optional[Callable[[Tuple[int, ...]], Tuple[Tuple[int, ...], ...]]] = None
    coordinates: str = "raw"
    # The atoms of a term are monomial[dist_end:input_end] (inputs) + monomial[constant_end:atom_end] (the
    # parameter atoms; None: to the end). Generator runtime_start + k is the run-time disturbance moment
    # runtime_slots[k] (an index into DisturbanceMoments.runtime), multiplying the term at run time.
    atom_end: Optional[int] = None
    runtime_start: int = 0
    runtime_slots: Tuple[int, ...] = ()
    # an approximate closure (algebra/approximate.ClosureRule): a term's factors -> the kept products replacing
    # them (None: unchanged)
    approximate: Optional[Callable[[tuple], Optional[list]]] = None
    # `factors` reads only the states and the generators from this one on (None: every generator)
    factors_from: Optional[int] = None


def raw_shape(system: LiftedSystem) -> Shape:
    with mpmath.workdps(50):   # constant atoms (pi, cos(1/10)) enter the folding at full precision
        constants = tuple(mpmath.mpf(_evaluate(atom.value)) for atom in system.constant_atoms)
    constant_end = len(system.variables) + len(system.disturbance_atoms) + len(system.input_atoms) + len(constants)
    return Shape(system.ring, system.updates, constants, constant_end)


def requested_basis(system: LiftedSystem) -> Tuple[List[Tuple[int, ...]], Dict[Tuple[int, ...], int], List[int]]:
    """The start of a basis: the requested moments once each, in the spec's order, as (basis, index of each
    exponent tuple, parent of each entry), every parent -1 (a root); TreeRing and the moment ODE grow it."""
    basis: List[Tuple[int, ...]] = []
    index: Dict[Tuple[int, ...], int] = {}
    parents: List[int] = []
    for request in system.requests:
        if request.exponents not in index:
            index[request.exponents] = len(basis)
            basis.append(request.exponents)
            parents.append(-1)
    return basis, index, parents


def complete(system: LiftedSystem, dependence: Dependence, moments: DisturbanceMoments, form: str,
             budget: Budget = Budget(), progress: Optional[Callable[[int, int], None]] = None,
             shape: Optional[Shape] = None, started: Optional[float] = None) -> Completion:
    """TreeRing; `started` (time.monotonic()) is when the budget's seconds began (the pipeline's start)."""
    shape = shape or raw_shape(system)
    n_vars = len(system.variables)
    n_dist = len(system.disturbance_atoms)
    n_inputs = len(system.input_atoms)
    state_end, dist_end, input_end = n_vars, n_vars + n_dist, n_vars + n_dist + n_inputs
    constant_end = shape.constant_end   # then the parameter atoms (central: then run-time moments, means, C)
    constants = list(shape.constants)
    key_factors = shape.factors
    atom_end, runtime_start, runtime_slots = shape.atom_end, shape.runtime_start, shape.runtime_slots
    closure = shape.closure or (lambda exponents: ())
    approximate = shape.approximate
    # a closure with derived moments (log-normal, gamma, expansion coefficients): the entries a factor stands for
    entries = approximate.factor_entries if approximate is not None and approximate.derives else None
    parametric = any(moments.parametric)
    started = time.monotonic() if started is None else started
    position = 0

    def check_time() -> None:
        if time.monotonic() - started > budget.max_seconds:
            raise NoClosureError(
                _request_location(system, basis, parents, position),
                f"expanding the update of moment {moment_name(basis[position], system.names)} did not finish "
                f"within {budget.max_seconds:g} seconds", "raise the limit with --max-seconds, or lower the "
                "degree of the model (the update is raised to the moment's powers and expanded)")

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

    basis, index, parents = requested_basis(system)
    for request in system.requests:
        for exponents in closure(request.exponents):
            if exponents not in index:
                index[exponents] = len(basis)
                basis.append(exponents)
                parents.append(index[request.exponents])
    degree = max((sum(b) for b in basis), default=0)
    # _check_budget stops before any moment above max_degree is expanded (the requested ones excepted)
    update_sets = (shape.updates,) if shape.mean_updates is None else (shape.updates, shape.mean_updates)
    packing = _Packing.for_expansion(shape.ring.ngens, update_sets, max(degree, budget.max_degree))
    if budget.max_degree > packing.max_degree:     # an absurd --max-degree: stop where the fields end
        budget = replace(budget, max_degree=packing.max_degree)
    if shape.mean_updates is None:
        powers = _Powers(shape.updates, packing, check_time)
    else:
        powers = _ShapePowers(shape, packing, check_time)
    updates: List[Tuple[Term, ...]] = []
    used_disturbance: Dict[Tuple[int, ...], mpmath.mpf] = {}
    factor_indices: Dict[tuple, Tuple[int, ...]] = {}                # factor key -> sorted basis indices
    derived: Dict[Tuple[int, ...], int] = {}     # derived moment -> j; its factor index is -1 - j until the end
    # What a ring monomial contributes, from four parts of it that recur far more often than whole monomials:
    # each part is the packed monomial under a mask (one integer AND), its meaning memoised on that integer.
    n_gens = shape.ring.ngens
    dist_mask = packing.mask(range(state_end, dist_end))
    if key_factors is None:
        factor_fields = range(state_end)
    elif shape.factors_from is None:
        factor_fields = range(n_gens)
    else:
        factor_fields = list(range(state_end)) + list(range(shape.factors_from, n_gens))
    factor_mask = packing.mask(factor_fields)
    runtime_fields = range(runtime_start, runtime_start + len(runtime_slots))
    atom_mask = packing.mask(list(range(dist_end, input_end)) + list(range(constant_end, atom_end or n_gens))
                             + list(runtime_fields))
    constant_mask = packing.mask(range(input_end, constant_end))
    disturbance_parts: Dict[int, tuple] = {}       # (folded moment or None: the moment is 0, run-time moments)
    factor_parts: Dict[int, Optional[tuple]] = {}  # the moment factors; None: a structural zero
    atom_parts: Dict[int, tuple] = {}              # (atoms, run-time moments of the runtime slots)
    constant_parts: Dict[int, tuple] = {}
    runtime_sums: Dict[tuple, tuple] = {}

    def disturbance_part(key: int) -> tuple:
        w = packing.unpack(key)[state_end:dist_end]
        if parametric:
            value, runtime = moments.split_value(w)
            if value and not runtime:
                used_disturbance[w] = value
        else:
            value, runtime = used_disturbance.setdefault(w, moments.value(w)), ()
        found = disturbance_parts[key] = (value._mpf_ if value else None, runtime)
        return found

    def factor_part(key: int) -> Optional[tuple]:
        monomial = packing.unpack(key)      # key_factors reads only the fields the mask keeps
        found = factor_parts[key] = (factors_of(monomial[:state_end]) if key_factors is None
                                     else key_factors(monomial))
        return found

    def atom_part(key: int) -> tuple:
        monomial = packing.unpack(key)
        extra = tuple(r for k, r in enumerate(runtime_slots) for _ in range(monomial[runtime_start + k]))
        found = atom_parts[key] = (monomial[dist_end:input_end] + monomial[constant_end:atom_end], extra)
        return found

    def constant_part(key: int) -> tuple:
        found = constant_parts[key] = packing.unpack(key)[input_end:constant_end]
        return found

    def runtime_sum(runtime: tuple, extra: tuple) -> tuple:
        found = runtime_sums[runtime, extra] = tuple(sorted(runtime + extra))
        return found

    with mpmath.workdps(50):
        folder = _Folder(constants)
        prec, rnd = folder.prec, folder.rounding
        mpf_add, mpf_abs = libmp.mpf_add, libmp.mpf_abs
        make_mpf = mpmath.mp.make_mpf
        while position < len(basis):
            if before_each_moment is not None:
                before_each_moment(system, position)
            alpha = basis[position]
            denominator = powers.denominator(alpha)
            folded: Dict[tuple, List[tuple]] = {}
            for count, (packed, coefficient) in enumerate(powers(alpha).items()):
                if count % 1024 == 1023:
                    check_time()
                key = packed & dist_mask
                d, runtime = disturbance_parts.get(key) or disturbance_part(key)
                if d is None:
                    continue
                key = packed & factor_mask
                fs = factor_parts.get(key, False)
                if fs is False:
                    fs = factor_part(key)
                if fs is None:
                    continue
                key = packed & atom_mask
                atoms, extra = atom_parts.get(key) or atom_part(key)
                if extra:
                    runtime = runtime_sums.get((runtime, extra)) or runtime_sum(runtime, extra)
                key = packed & constant_mask
                constant_powers = constant_parts.get(key)
                if constant_powers is None:
                    constant_powers = constant_part(key)
                value, magnitude = folder.product(coefficient, denominator, d, constant_powers)
                items = (((atoms, fs, runtime), value, magnitude),)
                if approximate is not None:
                    items = _closed_items(approximate, atoms, fs, runtime, value, magnitude, items, folder)
                for key, value, magnitude in items:
                    # slot: [sum, sum of magnitudes or None, sign]. While every term has one sign the rounded
                    # sum of magnitudes is |rounded sum| bit for bit (rounding to nearest is symmetric), so it
                    # is only accumulated from the first sign change on.
                    slot = folded.get(key)
                    if slot is None:
                        folded[key] = [value, None, value[0]]
                    elif slot[1] is None and value[0] == slot[2]:
                        slot[0] = mpf_add(slot[0], value, prec, rnd)
                    else:
                        if slot[1] is None:
                            slot[1] = mpf_abs(slot[0], prec, rnd)
                        slot[0] = mpf_add(slot[0], value, prec, rnd)
                        slot[1] = mpf_add(slot[1], magnitude, prec, rnd)
            # One sign throughout: no cancellation, significant unless exactly 0 (mantissa 0).
            kept = [(key, v) for key, (v, mag, _) in folded.items()
                    if (v[1] != 0 if mag is None else folder.significant(v, mag))]
            new = {f for (_, fs, _), _ in kept for f in fs}
            if entries is not None:
                new = {e for f in new for e in entries(f)}
            new = {f for f in new if f not in index}
            new = sorted(new | {c for f in new for c in closure(f) if c not in index}, key=_graded)
            for factor in new:
                index[factor] = len(basis)
                basis.append(factor)
                parents.append(position)
                degree = max(degree, sum(factor))
            for _, v in kept:
                if libmp.mpf_gt(mpf_abs(v, prec, rnd), _DOUBLE_MAX):
                    raise _out_of_range(system, moments, basis, parents, position, make_mpf(v))
            terms = []
            for (inputs, fs, runtime), v in kept:
                indices = factor_indices.get(fs)
                if indices is None:
                    indices = factor_indices[fs] = tuple(sorted(index[f] if f in index else
                                                                -1 - derived.setdefault(f, len(derived)) for f in fs))
                terms.append(Term(make_mpf(v), inputs, indices, runtime))
            terms.sort(key=lambda t: (t.input_powers, t.runtime_moments, t.factors) if parametric
                       else (t.input_powers, t.factors))
            updates.append(tuple(terms))
            position += 1
            if progress is not None:
                progress(position, len(basis))
            _check_budget(system, basis, parents, budget, started, degree, early=True)
    used = tuple(sorted(((w, v) for w, v in used_disturbance.items() if v and any(w)), key=lambda item: item[0]))
    if derived:
        updates = [tuple(Term(t.coefficient, t.input_powers, tuple(sorted(len(basis) - 1 - k if k < 0 else k
                                                                        for k in t.factors)), t.runtime_moments)
                         for t in terms) for terms in updates]
    return Completion(form, tuple(basis), tuple(parents), tuple(updates), used, tuple(moments.runtime),
                      shape.coordinates, approximate.closed if approximate is not None else (), tuple(derived))



def _closed_items(approximate, atoms, fs, runtime, value, magnitude, items, folder):
    """A term's (key, value, magnitude) with its closed factors replaced by the closure's products."""
    replaced = approximate(fs)
    if replaced is None:
        return items
    prec, rnd = folder.prec, folder.rounding
    out = []
    mpf_mul, mpf_abs = libmp.mpf_mul, libmp.mpf_abs
    for multiplier, kept in replaced:      # integers (algebra/approximate.py)
        if multiplier == 1:
            out.append(((atoms, kept, runtime), value, magnitude))
            continue
        scale = _SCALES.get(multiplier)
        if scale is None:      # few distinct multipliers recur: each one's mpf once
            scale = _SCALES[multiplier] = libmp.from_int(multiplier)
        scaled = mpf_mul(value, scale, prec, rnd)
        # |value| * |multiplier| rounded is |value * multiplier| rounded (rounding to nearest is symmetric), and
        # the magnitude of a term is |value| (_Folder.product): no second multiplication
        out.append(((atoms, kept, runtime), scaled, mpf_abs(scaled)))
    return out


_SCALES: dict = {}     # closure multiplier -> its exact mpf


_DOUBLE_MAX = mpmath.mpf(sys.float_info.max)._mpf_


def _out_of_range(system: LiftedSystem, moments: DisturbanceMoments, basis, parents, position: int, value):
    """A folded coefficient no double can hold: blame the disturbance law whose moment is out of range, or
    else the update of the state with the largest coefficient in the moment."""
    alpha = basis[position]
    shown = mpmath.nstr(value, 3)
    for w, v in list(moments._cache.items()):
        if isinstance(w, tuple) and all(isinstance(e, int) for e in w) and v and abs(v) > _DOUBLE_MAX_MP:
            law = moments.law_of(w)
            return SpecError(law.location, f"the disturbance moment {moments.name(system, w)} is "
                                  f"{mpmath.nstr(v, 3)}, outside the range of a double",
                                  "rescale the model (choose units in which its numbers are moderate)")
    states = {v.state for v, e in zip(system.variables, alpha) if e}
    updates = {s.name: s for s in system.spec.states}
    worst = max(sorted(states), key=lambda name: max(
        (abs(c) for var, u in zip(system.variables, system.updates) if var.state == name for c in u.values()),
        default=0))
    return SpecError(updates[worst].update.location,
                          f"a coefficient of the update of moment {moment_name(alpha, system.names)} is {shown}, "
                          f"outside the range of a double", "rescale the model (choose units in which its numbers "
                          "are moderate): this update raised to the moment's powers overflows")


_DOUBLE_MAX_MP = mpmath.mpf(sys.float_info.max)


def _evaluate(value):
    return value.evalf(60)


# Past this degree (and twice the requested one) a chain that the updates' structure keeps raising is
# reported as having no closure, instead of being followed to the degree budget (Lotka-Volterra: 21 s).
EARLY_DEGREE = 16
UPDATE_GROWTH_HINT = "an update of degree above 1 in a state raises the degree of every moment that contains it"


def _check_budget(system: LiftedSystem, basis, parents, budget: Budget, started: float, degree: int,
                  growth_hint: str = UPDATE_GROWTH_HINT, early: bool = False, witness=None) -> None:
    """`early`: explain structural growth before the budget runs out (the discrete updates' TreeRing).
    `witness`: a function of the budget reached returning what closure.growth_witness says of the system
    (by default, of its discrete updates), or raising its own diagnosis: a budget stop says the degree keeps growing only when the model's structure forces it."""
    # The requested degree is read only past EARLY_DEGREE: computing it per moment would be quadratic.
    if (early and degree > EARLY_DEGREE and degree > 2 * _requested_degree(system)
            and budget.max_degree <= Budget.max_degree):
        _explain_growth(system, basis, parents)
    reason = None
    if len(basis) > budget.max_moments:
        reason = (f"more than {budget.max_moments} moments", "raise the limit with --max-moments",
                  f"--max-moments limit ({budget.max_moments})")
    elif degree > budget.max_degree:
        reason = (f"a moment of degree above {budget.max_degree}", "raise the limit with --max-degree",
                  f"--max-degree limit ({budget.max_degree})")
    elif time.monotonic() - started > budget.max_seconds:
        reason = (f"{budget.max_seconds:g} seconds", "raise the limit with --max-seconds",
                  f"time budget ({budget.max_seconds:g} s, --max-seconds)")
    if reason is None:
        return
    shown, location = _growing_chain(system, basis, parents)
    if (witness or (lambda _: growth_witness(system)))(reason[0]):
        raise NoClosureError(location,
                             f"no finite moment closure found within {reason[0]}: the degree keeps growing along "
                             + " -> ".join(shown),
                             f"{reason[1]}, or change the model: {growth_hint}")
    # No structural growth: the model may close beyond the budget, so say only where the search stopped.
    raise NoClosureError(location,
                         f"the completion stopped at the {reason[2]} before the basis closed "
                         f"({len(basis)} moments so far, up to degree {degree}; the deepest came along "
                         + " -> ".join(shown) + ")",
                         f"{reason[1]}: the model's updates do not force the degree to grow, so a larger budget "
                         "may close it")


def _growing_chain(system: LiftedSystem, basis, parents):
    """The chain of moments that led to the deepest one (shortened), and where its root was requested."""
    deepest = max(range(len(basis)), key=lambda i: (sum(basis[i]), -i))
    chain = [deepest]
    while parents[chain[-1]] >= 0:
        chain.append(parents[chain[-1]])
    chain.reverse()
    names = [moment_name(basis[i], system.names) for i in chain]
    shown = names if len(names) <= 8 else names[:4] + ["..."] + names[-3:]
    return shown, _request_location(system, basis, parents, chain[0])


_EXPLAINED = "_growth_explained"


def _requested_degree(system: LiftedSystem) -> int:
    return max((sum(r.exponents) for r in system.requests), default=1)


def _explain_growth(system: LiftedSystem, basis, parents) -> None:
    """Raise the plain no-closure error if the updates' structure forces the growth (once per system)."""
    if getattr(system, _EXPLAINED, False):
        return
    object.__setattr__(system, _EXPLAINED, True)
    witness = growth_witness(system)
    if witness is None:
        return
    i, term = witness
    variable = system.variables[i]
    state = next(s for s in system.spec.states if s.name == variable.state)
    shown, _ = _growing_chain(system, basis, parents)
    raise NoClosureError(
        _culprit_location(state, system, term),
        f"the model has no finite moment closure: the update of '{variable.name}' contains "
        f"{moment_name(term, system.names)}, which raises the degree of every moment of '{variable.name}' "
        f"(the basis grows along " + " -> ".join(shown) + ")",
        "exact closure needs a degree no update raises: a state's update may be nonlinear only in states it "
        "does not feed back into (y: y + x^2 with x: x + w closes); this model needs an approximate closure, "
        "which treeringc does not make")


def _culprit_location(state, system: LiftedSystem, term) -> object:
    """Where the monomial `term` of a state's update was written: the update itself, or, for the
    Euler-Maruyama step of an SDE, the drift when the drift has that degree (else the diffusion)."""
    if state.drift is None:
        return state.update.location
    symbols = [system.spec.symbol(name) for name in system.spec.state_names]
    try:
        drift_degree = sympy.Poly(state.drift.expr, *symbols).total_degree()
    except sympy.PolynomialError:     # cos/sin of an angle: not a polynomial in the states
        return state.drift.location
    return state.drift.location if drift_degree >= sum(term) else state.update.location


def _request_location(system: LiftedSystem, basis, parents, index: int):
    """Where the spec requested the moment whose completion needed basis[index]."""
    while parents[index] >= 0:
        index = parents[index]
    return next(r.location for r in system.requests if r.exponents == basis[index])
