"""Stage 5: TreeRing (Algorithm 1 of the paper), iterative, over a sparse polynomial ring.

For each moment alpha of the basis, E[x_{t+1}^alpha] = E[prod_i f_i(x_t, w_t, u_t)^alpha_i]. The product
is built from memoised powers, its disturbance part is replaced by exact disturbance moments, and its state
part is either kept whole (unreduced form) or split into independent factors (reduced form). Every factor not
yet in the basis joins it; the search ends when nothing new appears or a budget is exhausted.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Tuple

import mpmath
import sympy
from mpmath import libmp

from .closure import growth_witness
from .dependence import Dependence
from ..errors import NoClosureError, SpecError
from .lift import LiftedSystem
from ..laws.moment_values import DisturbanceMoments
from ..options import Budget  # noqa: F401 - re-exported

# A folded coefficient smaller than this fraction of the magnitudes that produced it is a cancellation to 0.
CANCELLATION = mpmath.mpf(10) ** -35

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
    # the derived moments the closed terms read (algebra/lognormal.py keys): factor index len(basis) + j of a
    # term is derived moment j, computed from the moments before each step (the IR's closure program)
    derived: Tuple[Tuple[int, ...], ...] = ()


def moment_name(exponents: Tuple[int, ...], names: Tuple[str, ...]) -> str:
    parts = [name if e == 1 else f"{name}^{e}" for name, e in zip(names, exponents) if e]
    return "*".join(parts) if parts else "1"


def _graded(exponents: Tuple[int, ...]):
    return (sum(exponents), tuple(-e for e in exponents))


class _Powers:
    """f^alpha, memoised: f^alpha = f^(alpha - e_i) * f_i, with i the last variable in alpha.

    Each update is kept as an integer polynomial g_i = D_i * f_i (a plain dict, exponent tuple -> int), so the
    inner loop multiplies Python ints instead of rationals; `denominator(alpha)` is prod D_i^alpha_i. The
    products visit monomials in the same order as `PolyElement.__mul__`, so sums downstream are unchanged.
    """

    def __init__(self, ring, updates, check: Callable[[], None] = lambda: None):
        self.check = check    # called after every multiplication: one moment's expansion can be huge
        self.monomial_mul = ring.monomial_mul
        self.denominators = []
        self.updates = []
        for update in updates:
            scale = 1
            for coefficient in update.values():
                scale = scale * int(coefficient.denominator) // math.gcd(scale, int(coefficient.denominator))
            self.denominators.append(scale)
            self.updates.append([(monomial, int(c.numerator) * (scale // int(c.denominator)))
                                 for monomial, c in update.items()])
        self.cache = {tuple(0 for _ in updates): {ring.zero_monom: 1}}

    def denominator(self, alpha: Tuple[int, ...]) -> int:
        result = 1
        for scale, e in zip(self.denominators, alpha):
            if e and scale != 1:
                result *= scale ** e
        return result

    def __call__(self, alpha: Tuple[int, ...]) -> Dict[tuple, int]:
        chain = []
        current = alpha
        while current not in self.cache:
            i = max(k for k, e in enumerate(current) if e)
            chain.append(i)
            current = current[:i] + (current[i] - 1,) + current[i + 1:]
        value = self.cache[current]
        for i in reversed(chain):
            current = current[:i] + (current[i] + 1,) + current[i + 1:]
            value = self._multiply(value, self.updates[i])
            self.cache[current] = value
            self.check()
        return value

    def _multiply(self, left: Dict[tuple, int], right) -> Dict[tuple, int]:
        product: Dict[tuple, int] = {}
        get = product.get
        monomial_mul = self.monomial_mul
        for exp1, v1 in left.items():
            for exp2, v2 in right:
                exp = monomial_mul(exp1, exp2)
                product[exp] = get(exp, 0) + v1 * v2
        for exp in [exp for exp, v in product.items() if not v]:
            del product[exp]
        return product


class _Folder:
    """Folds exact rational coefficients, disturbance moments and constants into one high-precision number.

    Works on mpmath's raw (sign, mantissa, exponent, bitcount) tuples with exactly the operations, precision
    and rounding that mpf arithmetic would use, so every folded coefficient is bit for bit the same as
    `mpf(p) / q * d * c**e`; products are cached because few distinct (coefficient, moment) pairs recur.
    """

    def __init__(self, constants):
        self.prec, self.rounding = mpmath.mp._prec_rounding   # what the mpf operators read, e.g. [169, 'n']
        self.constants = [c._mpf_ for c in constants]
        self.cancellation = CANCELLATION._mpf_
        self.cache: Dict[tuple, tuple] = {}

    def product(self, numerator: int, denominator: int, disturbance, constant_powers) -> tuple:
        key = (numerator, denominator, disturbance, constant_powers)
        found = self.cache.get(key)
        if found is None:
            prec, rnd = self.prec, self.rounding
            g = math.gcd(numerator, denominator)
            p, q = numerator // g, denominator // g
            value = libmp.mpf_div(libmp.mpf_pos(libmp.from_int(p), prec, rnd), libmp.from_int(q), prec, rnd)
            value = libmp.mpf_mul(value, disturbance, prec, rnd)
            for k, e in enumerate(constant_powers):
                if e:
                    value = libmp.mpf_mul(value, libmp.mpf_pow_int(self.constants[k], e, prec, rnd), prec, rnd)
            found = self.cache[key] = (value, libmp.mpf_abs(value, prec, rnd))
        return found

    def significant(self, value, magnitude) -> bool:
        """|value| > magnitude * CANCELLATION: otherwise the sum cancelled to (numerically) zero."""
        prec, rnd = self.prec, self.rounding
        return libmp.mpf_gt(libmp.mpf_abs(value, prec, rnd), libmp.mpf_mul(magnitude, self.cancellation, prec, rnd))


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


def raw_shape(system: LiftedSystem) -> Shape:
    with mpmath.workdps(50):   # constant atoms (pi, cos(1/10)) enter the folding at full precision
        constants = tuple(mpmath.mpf(_evaluate(atom.value)) for atom in system.constant_atoms)
    constant_end = len(system.variables) + len(system.disturbance_atoms) + len(system.input_atoms) + len(constants)
    return Shape(system.ring, system.updates, constants, constant_end)


class _ShapePowers:
    """Moments of order 1 expand `mean_updates`, every other one `updates` (the central form)."""

    def __init__(self, shape: Shape, check: Callable[[], None]):
        self.general = _Powers(shape.ring, shape.updates, check)
        self.means = _Powers(shape.ring, shape.mean_updates, check)

    def _pick(self, alpha):
        return self.means if sum(alpha) == 1 else self.general

    def denominator(self, alpha):
        return self._pick(alpha).denominator(alpha)

    def __call__(self, alpha):
        return self._pick(alpha)(alpha)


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
    # a closure with derived moments (log-normal, expansion coefficients): the basis entries a factor stands for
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

    if shape.mean_updates is None:
        powers = _Powers(shape.ring, shape.updates, check_time)
    else:
        powers = _ShapePowers(shape, check_time)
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
    updates: List[Tuple[Term, ...]] = []
    used_disturbance: Dict[Tuple[int, ...], mpmath.mpf] = {}
    factor_indices: Dict[tuple, Tuple[int, ...]] = {}                # factor key -> sorted basis indices
    raw_disturbance: Dict[Tuple[int, ...], Optional[tuple]] = {}   # None: the moment is 0
    derived: Dict[Tuple[int, ...], int] = {}     # derived moment -> j; its factor index is -1 - j until the end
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
            for count, (monomial, coefficient) in enumerate(powers(alpha).items()):
                if count % 1024 == 1023:
                    check_time()
                w = monomial[state_end:dist_end]
                if w in raw_disturbance:
                    d, runtime = raw_disturbance[w]
                else:
                    if parametric:
                        value, runtime = moments.split_value(w)
                        if value and not runtime:
                            used_disturbance[w] = value
                    else:
                        value, runtime = used_disturbance.setdefault(w, moments.value(w)), ()
                    d, _ = raw_disturbance[w] = (value._mpf_ if value else None, runtime)
                if d is None:
                    continue
                if key_factors is None:
                    fs = factors_of(monomial[:state_end])
                else:
                    fs = key_factors(monomial)
                    if fs is None:
                        continue
                atoms = monomial[dist_end:input_end] + monomial[constant_end:atom_end]
                if runtime_slots:
                    extra = tuple(r for k, r in enumerate(runtime_slots) for _ in range(monomial[runtime_start + k]))
                    if extra:
                        runtime = tuple(sorted(runtime + extra))
                value, magnitude = folder.product(coefficient, denominator, d, monomial[input_end:constant_end])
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
