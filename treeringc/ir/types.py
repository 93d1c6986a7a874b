"""The moment-system IR: the frozen data every backend reads, and nothing that builds it.

Takes nothing (plain data types); gives `MomentSystem` (the basis, its update terms, the initial moments,
parameters, constraints, coordinates and notes: the same data for every language) and its parts: `Term`,
`InputAtom`, `InitialState`, `InitialUnit`, `InitialGroup`, `GaussianStart`, `ConstraintMoments`,
`RuntimeExponential`, `Integrator`, `ParameterInfo`, `ParameterCheck`. Everything is names, float coefficients (rounded once,
from high precision), index tuples and run-time programs (treeringc.ir.runtime): backends never see SymPy
rings, laws or the spec's YAML. The builders live beside it (initial, parameters, constraints, time, build).
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import compress
from operator import itemgetter
from typing import Callable, Dict, Iterable, List, Optional, Tuple

from ..errors import Location
from .runtime import EMPTY, RuntimeProgram


@dataclass(frozen=True)
class InputAtom:
    """A run-time atom: a quantity multiplying terms of the updates, with the stage at which it is known.

    Stage "step" (per step, from the inputs): an input itself (kind "input"), or cos/sin of a linear phase
    of inputs (kind "cos"/"sin"; a phase coefficient may be scaled by a prepared atom, `scales`).
    Stage "prepare" (kind "prepared", once per call, from the parameters): its value is the output
    `a<index>` of `MomentSystem.prepare`.
    Kind "computed" (stage "step"): a run-time coefficient that is not a linear phase of inputs (dt*v*kappa,
    tan(delta), cos(dt*v*tan(delta)/L), a disturbance moment at an input-dependent frequency): its value is
    the output `output` of `MomentSystem.step_coefficients`, computed once per step from the inputs and the
    parameters and shared by every term that reads it."""

    kind: str                                   # "input", "cos", "sin" or "prepared"
    phase: Tuple[Tuple[int, float], ...]        # (input index, coefficient)
    offset: float
    text: str                                   # for comments and JSON, e.g. "cos(0.1*u_theta)"
    stage: str = "step"
    scales: Tuple[Optional[int], ...] = ()      # per phase entry: a prepared atom multiplying its coefficient
    parameters: Tuple[str, ...] = ()            # the parameters its value depends on
    formula: str = ""                           # a prepared atom's closed form, readable (for reports)
    offset_atom: Optional[int] = None           # a prepared atom added to the phase (cos(dt*u + bias))
    output: str = ""                            # a computed atom: its output of `step_coefficients`
    inputs_read: Tuple[str, ...] = ()           # a computed atom: the inputs its value depends on
    # a folded coefficient (treeringc.ir.fold): a computed atom that is a sum of products of other atoms, one
    # term group's coefficient; not checked itself, as the computed atoms it `reads` are computed and checked
    folded: bool = False
    reads: Tuple[int, ...] = ()


RuntimeAtom = InputAtom


@dataclass(frozen=True)
class ParameterInfo:
    """A run-time parameter of the spec as the generated code declares it: `p<i>` is bound from the
    argument `name` (in `MomentSystem.parameters` order), `default` when the caller gives none."""

    name: str
    default: float
    description: str


@dataclass(frozen=True)
class ParameterCheck:
    """A condition on the parameters the generated code checks before anything else: output `name` of
    `MomentSystem.checks` must be > 0 (relation ">") or >= 0 (">="); otherwise the parameters are invalid and
    `parameter` (an index into `parameters`, the first the condition depends on) is reported."""

    name: str
    relation: str
    parameter: int
    message: str


@dataclass(frozen=True)
class Term:
    """coefficient * prod(input atom j ^ input_powers[j]) * prod(moment k for k in factors): one term of an
    update, a moment ODE's right-hand side or a coordinate change (factors () is the 1)."""

    coefficient: float
    input_powers: Tuple[int, ...]               # per entry of `MomentSystem.input_atoms`
    factors: Tuple[int, ...]                    # basis indices of the moments multiplied


# A step whose coefficients are folded (treeringc.ir.fold) has thousands of atoms and each term's input_powers
# has one entry per atom, nearly all 0: what the printers need (the atoms read, the powers at them) is found
# by C-level scans (compress, itemgetter) and once per distinct power tuple, not per entry in Python.

def distinct_powers(terms: Iterable[Term]) -> List[Tuple[int, ...]]:
    """The distinct input_powers tuples of `terms`: told apart by identity first (a folded step's terms share
    one padded tuple per distinct value, and a tuple's hash reads every entry), then by value."""
    return list(set({id(t.input_powers): t.input_powers for t in terms}.values()))


def used_atoms(terms: Iterable[Term]) -> List[int]:
    """The atoms any of `terms` reads (a power above 0), ascending."""
    found = set()
    for powers in distinct_powers(terms):
        found.update(compress(range(len(powers)), powers))
    return sorted(found)


def raised_atoms(terms: Iterable[Term]) -> List[Tuple[int, int]]:
    """The (atom, power) pairs of `terms` with a power above 1, ascending."""
    return sorted({(j, powers[j]) for powers in distinct_powers(terms)
                   for j in compress(range(len(powers)), powers) if powers[j] > 1})


def powers_at(used: List[int]) -> Callable[[Tuple[int, ...]], Tuple[int, ...]]:
    """The function giving an input_powers tuple's entries at the positions `used` (memoised per tuple)."""
    if not used:
        return lambda powers: ()
    pick = itemgetter(*used)
    seen: Dict[Tuple[int, ...], Tuple[int, ...]] = {}

    def restricted(powers: Tuple[int, ...]) -> Tuple[int, ...]:
        found = seen.get(powers)
        if found is None:
            found = seen[powers] = pick(powers) if len(used) > 1 else (pick(powers),)
        return found
    return restricted


@dataclass(frozen=True)
class InitialState:
    """How one declared state enters the initial moments."""

    name: str
    is_angle: bool
    needed: Tuple[Tuple[int, ...], ...]          # (k,) for E[x^k]; (m, n) for E[cos^m sin^n]
    law: Optional[str]                          # description of the spec's law, None when there is none
    law_values: Optional[Tuple[float, ...]]     # the needed moments under that law (None if parametric)
    law_outputs: Tuple[str, ...] = ()           # when the law depends on parameters: outputs of `initial_laws`


@dataclass(frozen=True)
class InitialUnit:
    """One independent initial law of the spec: a state's own law (or none), or a joint law of a group.

    Keys are flattened over `states` (declared order): (k,) per polynomial state, (m, n) per angle."""

    states: Tuple[int, ...]                      # declared-state indices, in declared order
    name: Optional[str]                          # the joint law's group name, None for a state's own law
    law: Optional[str]                           # description of the law, None when there is none
    needed: Tuple[Tuple[int, ...], ...]
    values: Optional[Tuple[float, ...]]          # the needed moments under the law
    # the law as a normal, when it is one (normal, point, mvnormal): mean and covariance over `states`
    gaussian: Optional[Tuple[Tuple[float, ...], Tuple[Tuple[float, ...], ...]]]
    # a law that depends on parameters: per needed key, the output of `MomentSystem.initial_laws` giving it
    outputs: Tuple[str, ...] = ()
    parameters: Tuple[str, ...] = ()             # the parameters those outputs read, sorted


@dataclass(frozen=True)
class InitialGroup:
    """Declared states whose initial moments factor from every other group's (dependence.initial_groups):
    `program` computes their moments under a multivariate normal in closed form, output `e<j>` for needed key
    j (flattened as in InitialUnit), from inputs `mean<i>` and `cov<i>_<j>` (i <= j, group-local indices)."""

    states: Tuple[int, ...]
    kinds: Tuple[str, ...]                       # "poly" or "angle" per state
    needed: Tuple[Tuple[int, ...], ...]
    laws: Tuple[int, ...]                        # the InitialUnits inside the group
    program: RuntimeProgram


@dataclass(frozen=True)
class GaussianStart:
    """The normal start of the C and C++ targets (`NAME_initial_moments_gaussian`): the states `states` are
    jointly normal with a mean and covariance given at run time (the states of the spec's joint laws, or every
    state when it has none), the others (`rest`) are points. Each initial group's program runs with its inputs
    bound by `bindings` (per group, per program input: ("mean", a), ("cov", a, b) with a <= b indices into
    `states`, ("rest", r) an index into `rest`, or ("zero",)); moment k is the product of its group factors
    (`MomentSystem.initial_group_factors`)."""

    states: Tuple[int, ...]                      # declared-state indices, declared order
    rest: Tuple[int, ...]
    # (a, b), a < b: states in different initial groups, whose covariance the moment system assumes zero
    independent: Tuple[Tuple[int, int], ...]
    bindings: Tuple[Tuple[Tuple[str, Tuple], ...], ...]


@dataclass(frozen=True)
class ConstraintMoments:
    """E[g] and E[g^2] of a constraint's violation g as sums of coefficient(args) * product of moments.

    Coefficients are SymPy polynomials of the symbols `arg_symbols` (named `arg0`, `arg1`, ... in the order of
    `args`) with float coefficients, which each printer spells in its language."""

    name: str
    condition: str
    description: str
    args: Tuple[str, ...]
    arg_symbols: Tuple[object, ...]
    mean: Tuple[Tuple[object, Tuple[int, ...]], ...]
    second: Tuple[Tuple[object, Tuple[int, ...]], ...]
    added: Tuple[str, ...]                       # basis moments the constraint added
    parameters: Tuple[str, ...] = ()             # the run-time parameters its coefficients depend on
    # Central coordinates: `second` is empty and `variance` holds Var[g] as terms like `mean`'s, whose
    # coefficients (the Taylor coefficients of g at the means, treeringc/algebra/constraints.py) are
    # expressions of the args, the parameters and the means: `means` pairs each mean's symbol with its basis index.
    variance: Tuple[Tuple[object, Tuple[int, ...]], ...] = ()
    means: Tuple[Tuple[object, int], ...] = ()
    # `order: 4`: terms like `mean`'s of E[g^3] and E[g^4] (raw), or of the third and fourth central moments
    # of g (central); empty at order 2
    order: int = 2
    higher: Tuple[Tuple[Tuple[object, Tuple[int, ...]], ...], ...] = ()
    # raw coordinates at order 4: `higher` unmultiplied, for printers: E[g^3] and E[g^4] with coefficients the
    # unexpanded products of g's own coefficients, far fewer operations than `higher`'s products multiplied out
    # (empty in central coordinates, whose `higher` has cancelled symbolically what this form would in rounding,
    # and when a product's moment is not in the basis)
    unexpanded: Tuple[Tuple[Tuple[object, Tuple[int, ...]], ...], ...] = ()


@dataclass(frozen=True)
class RuntimeExponential:
    """The exact step of a moment ODE dm/dt = A(u) m + b(u) whose matrix A depends on the inputs, taken at run
    time as the action of the exponential of the augmented operator on [m; 1]: over s substeps of h = dt / s,
    m <- m + sum_{k=1..order} w_k with w_1 = h (A m + b) and w_{k+1} = h / (k + 1) A w_k (`linear` spells A(u) m,
    `forcing` b(u)). s = max(1, ceil(dt * bound(u) / theta)), where bound(u) = sum of `norm_bound` terms
    coefficient * prod |u_i|^p * prod |a_j|^q is an upper bound of the infinity norm of A(u) (cos/sin atoms
    bounded by 1, a prepared atom a_j, a coefficient that depends on the parameters, by its absolute value), so
    ||A h|| <= theta and the truncation leaves at most theta^order / (order + 1)! e^theta of the increment.
    An input whose substep count is not finite or exceeds max_substeps gives NaN; parameters whose part of the
    bound (`fixed_bound`, the terms without inputs) alone exceeds it are refused when they are prepared, naming
    the first parameter that part reads."""

    linear: Tuple[Tuple[Term, ...], ...]
    forcing: Tuple[Tuple[Term, ...], ...]
    # (power of |u_i| per input, (prepared atom index, power of its absolute value) pairs, coefficient)
    norm_bound: Tuple[Tuple[Tuple[int, ...], Tuple[Tuple[int, int], ...], float], ...]
    order: int = 18
    theta: float = 1.0
    max_substeps: int = 1 << 20
    # the spec's `discretise: exact`, which asked for it: where a target that cannot take it points its refusal
    origin: Optional[Location] = None
    # When A is known per call: "prepare" when A reads parameters alone (no input), so the substeps are the same
    # at every step of a call and the preparation of the parameters takes them once, as matrices: one substep
    # is y = T x + F c (T = sum_k (h A)^k / k!, F = h sum_k (h A)^(k-1) / k! on the forcing values c, b's rows
    # `forcing_rows`), the flow is Phi = T^s and the gain G = (I + T + ... + T^(s-1)) F (by squaring of
    # [[T, F], [0, I]]), and the step is Phi m + G c(u). "step": A reads inputs, the substeps run every step.
    stage: str = "step"
    # "prepare" when b reads no input either: then G c is computed once too (one gain column, its value 1)
    forcing_stage: str = "step"

    @property
    def forcing_rows(self) -> Tuple[int, ...]:
        """The rows of b that have terms: the forcing values c the gain G multiplies."""
        return tuple(k for k, terms in enumerate(self.forcing) if terms)

    @property
    def flow_pattern(self) -> Tuple[Tuple[int, ...], ...]:
        """Per moment i, the moments j whose flow entry Phi_ij can be non-zero, ascending: those from which i is
        reached in the graph of A (row k reads its terms' factors), i itself included. Every other entry of a
        power series in A (the flow, and the gain's rows for the forcing rows) is an exact 0, which a step
        can skip without changing a bit of a finite result."""
        reads = [{j for term in terms for j in term.factors} for terms in self.linear]
        pattern = []
        for i in range(len(self.linear)):
            reached, stack = {i}, [i]
            while stack:
                for j in reads[stack.pop()] - reached:
                    reached.add(j)
                    stack.append(j)
            pattern.append(tuple(sorted(reached)))
        return tuple(pattern)

    @property
    def fixed_bound(self) -> Tuple[Tuple[Tuple[Tuple[int, int], ...], float], ...]:
        """The terms of the bound that read no input (constants and prepared atoms): known once per call."""
        return tuple((prepared, c) for powers, prepared, c in self.norm_bound if not any(powers))


@dataclass(frozen=True)
class Integrator:
    """`step` as a numerical integrator of the closed moment ODE (an approximate closure of an SDE with
    `discretise: exact`): `MomentSystem.updates` then hold dm/dt = F(m, u), the closure program computing the
    derived moments first, and `step` takes `substeps` classical fourth-order Runge-Kutta steps of
    h = time_step / substeps with the inputs held constant (4 evaluations of F each)."""

    method: str                 # "rk4": the only one built
    substeps: int
    time_step: float

    @property
    def description(self) -> str:
        return (f"classical fourth-order Runge-Kutta (RK4), {self.substeps} fixed substep"
                f"{'s' if self.substeps != 1 else ''} of h = {self.time_step!r}/{self.substeps} per step")


@dataclass(frozen=True)
class ClosureInfo:
    """The spec's approximate closure (`closure:`), as every printer, `basis` and `verify` say it: `method`
    at `order`; `exact` when the system closed exactly (the setting is then unused and the step is exact);
    otherwise `closed` lists each central moment above the order that the step replaced, with the expression
    it was replaced by, and `variances` the basis indices of the variances C[x^2] the generated code checks
    (a negative one, or a NaN anywhere, means the closure broke down)."""

    method: str
    order: int
    exact: bool
    closed: Tuple[Tuple[str, str], ...] = ()
    variances: Tuple[int, ...] = ()
    # Taylor truncations of random angle increments (algebra/taylor.py) and of smooth functions of random states
    # about the running mean (algebra/smooth.py, whose coefficients are derived moments)
    truncations: Tuple[str, ...] = ()
    # derived moments (log-normal, gamma; normal of several products, C_N): (name, formula) of each the step reads,
    # computed before every step by MomentSystem.closure_program
    derived: Tuple[Tuple[str, str], ...] = ()
    degree: int = 0                        # the Taylor degree of the truncations (`taylor: N`, by default the order)

    @property
    def approximate(self) -> bool:
        return not self.exact

    @property
    def summary(self) -> str:
        """One line: what the closure did."""
        if self.exact:
            return f"closes exactly; the closure setting ({self.method}, order {self.order}) is unused"
        angles = [t for t in self.truncations if t.startswith("cos/sin(")]     # algebra/taylor.py's labels
        expanded = len(self.truncations) - len(angles)                          # algebra/smooth.py's
        centred = sum("Taylor about the running mean" in t for t in angles)     # taylor.centred_label's
        return (f"approximate: the {self.method} closure at order {self.order} expresses {len(self.closed)} central "
                f"moment{'s' if len(self.closed) != 1 else ''} above order {self.order} through those up to "
                f"it ({DESCRIPTIONS[self.method]})" + (f", and {len(angles) - centred} cos/sin of a random angle "
                f"increment Taylor-truncated" if len(angles) > centred else "") + (
                f", and {centred} cos/sin of a random angle increment truncated (Taylor about the running mean, "
                f"degree {self.degree})" if centred else "") + (
                f", and {expanded} smooth function{'s' if expanded != 1 else ''} of random states expanded "
                f"(Taylor about the running mean, degree {self.degree})" if expanded else ""))


DESCRIPTIONS = {"zero": "central moments above the order are 0",
                "normal": "cumulants above the order are 0; at order 2, Isserlis from the covariance",
                "lognormal": "the central moments of the log-normal law of the current means and covariances, "
                             "C_LN[x^b], computed before each step",
                "gamma": "the central moments of the multivariate gamma law (Lakatos et al. 2015) of the current means "
                         "and covariances, C_Gamma[x^b], computed before each step"}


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
    initial_units: Tuple[InitialUnit, ...]
    # per moment: (law index, index into its `needed`), and (group index, index into its `needed`)
    initial_unit_factors: Tuple[Tuple[Tuple[int, int], ...], ...]
    initial_groups: Tuple[InitialGroup, ...]
    initial_group_factors: Tuple[Tuple[Tuple[int, int], ...], ...]
    # the initial moments under the spec's own laws (each rounded once), None when a state has no law
    initial_default: Optional[Tuple[float, ...]]
    gaussian_start: GaussianStart
    mean_vars: Tuple[str, ...]
    mean_index: Tuple[int, ...]
    covariance_vars: Tuple[str, ...]
    covariance_mean_index: Tuple[int, ...]
    covariance_index: Tuple[Tuple[int, ...], ...]  # E[p_a p_b] (central: C[p_a p_b])
    # "raw": E[x^alpha] throughout. "central": order-1 entries are means, the others central moments
    # (treeringc/algebra/central.py), with the raw moments of the same exponents reached through to_raw/from_raw.
    coordinates: str = "raw"
    raw_moments: Tuple[str, ...] = ()              # central: the raw name of each entry
    to_raw: Tuple[Tuple[Term, ...], ...] = ()       # central: raw entry k as a polynomial of the central state
    from_raw: Tuple[Tuple[Term, ...], ...] = ()     # central: central entry k as a polynomial of the raw state
    # run-time parameters (empty: everything is folded, the generated code is today's)
    parameters: Tuple[ParameterInfo, ...] = ()
    checks: RuntimeProgram = EMPTY                 # values the parameter checks test, over p0, p1, ...
    parameter_checks: Tuple[ParameterCheck, ...] = ()
    prepare: RuntimeProgram = EMPTY                # the prepared atoms a<j>, over p0, p1, ...
    initial_laws: RuntimeProgram = EMPTY           # parametric initial-law moments, over p0, p1, ...
    # run-time coefficients computed once per step (the computed atoms b<j>), over u0, u1, ... and p0, p1, ...
    step_coefficients: RuntimeProgram = EMPTY
    constraints: Tuple[ConstraintMoments, ...] = ()
    # Continuous-time specs: what one step is (for docstrings), its length, and (discretise: exact) the moment
    # ODE dm/dt as terms over the same basis.
    notes: Tuple[str, ...] = ()
    # located notes `compile` prints after a successful run (a choice the compiler made for the spec)
    compile_notes: Tuple[str, ...] = ()
    time_step: Optional[float] = None
    rhs: Optional[Tuple[Tuple[Term, ...], ...]] = None
    # discretise: exact with inputs inside A: the step is a run-time exponential (`updates` then holds A(u) m)
    exponential: Optional[RuntimeExponential] = None
    # an approximate closure of an SDE (discretise: exact): `updates` hold dm/dt, integrated over a step by this
    integrator: Optional[Integrator] = None
    # the spec's `closure:` (None: exact, no setting); approximate when `closure.approximate`
    closure: Optional[ClosureInfo] = None
    # Derived moments (log-normal, gamma; the normal closure's of several products, C_N[...]): each
    # computed before every step from the current moments by `closure_program` (inputs m<k>: basis entry k;
    # outputs z<j>: derived moment j), and read by the step's terms as factor index n_moments + j.
    derived_moments: Tuple[str, ...] = ()
    closure_program: RuntimeProgram = EMPTY

    @property
    def approximate(self) -> bool:
        return self.closure is not None and self.closure.approximate

    @property
    def central(self) -> bool:
        return self.coordinates == "central"

    @property
    def n_moments(self) -> int:
        return len(self.moments)

    @property
    def computed_atoms(self) -> Tuple[int, ...]:
        """The named run-time coefficients computed per step (checked, with error codes 1, 2, ... in this
        order); the folded coefficients that read them are `folded_atoms`."""
        return tuple(j for j, atom in enumerate(self.input_atoms) if atom.kind == "computed" and not atom.folded)

    @property
    def folded_atoms(self) -> Tuple[int, ...]:
        return tuple(j for j, atom in enumerate(self.input_atoms) if atom.folded)

    def atoms_computed(self, atoms) -> Tuple[int, ...]:
        """`atoms` (indices into input_atoms) and the computed atoms their folded coefficients read: what a
        step that reads `atoms` computes, in index order."""
        return tuple(sorted(set(atoms) | {k for j in atoms for k in self.input_atoms[j].reads}))

    @property
    def prepared_atoms(self) -> Tuple[int, ...]:
        return tuple(j for j, atom in enumerate(self.input_atoms) if atom.stage == "prepare")

    def parameter_local(self, i: int) -> str:
        return f"p{i}"

    def update_text(self, k: int) -> str:
        """The update of moment k, as a person writes it (see `terms_text`)."""
        return self.terms_text(self.updates[k])

    def rhs_text(self, k: int) -> str:
        """d/dt E[moment k] of the moment ODE."""
        return self.terms_text(self.rhs[k])

    def terms_text(self, terms) -> str:
        """Terms as a person writes them: `E[x] + 0.5*u*E[v] - 2*E[y]` (no coefficient 1, integers without
        '.0', subtraction for negative terms); each coefficient is the shortest decimal that reads back as
        the same double."""
        parts = []
        for term in terms:
            # a coefficient that is a sum (s^2 + 2*mu) in parentheses, so that it reads as one factor
            texts = [(f"({a.text})" if _is_sum(a.text) else a.text, p)
                     for a, p in zip(self.input_atoms, term.input_powers) if p]
            factors = [text if p == 1 else f"{text}^{p}" for text, p in texts]
            names = self.moments + self.derived_moments       # a derived moment of a closure after the basis
            factors += [names[i] if self.central else f"E[{names[i]}]" for i in term.factors]
            magnitude = abs(term.coefficient)
            if magnitude != 1.0 or not factors:
                factors.insert(0, _number_text(magnitude))
            parts.append(("-" if term.coefficient < 0 else "+", "*".join(factors)))
        if not parts:
            return "0"
        text = ("-" if parts[0][0] == "-" else "") + parts[0][1]
        return text + "".join(f" {sign} {body}" for sign, body in parts[1:])


def _is_sum(text: str) -> bool:
    """Whether `text` has a + or - between terms outside any parentheses (cos(u + 1) has not)."""
    depth = 0
    for position, char in enumerate(text):
        depth += char == "("
        depth -= char == ")"
        if depth == 0 and char in "+-" and text[position - 1:position] == " ":
            return True
    return False


def _number_text(value: float) -> str:
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def central_zero(exponents, keys) -> bool:
    """In central coordinates, whether an entry of order >= 2 whose independent factors have the keys
    `keys` vanishes: one factor of order 1 is a first central moment, 0."""
    return sum(exponents) > 1 and any(sum(key) == 1 for key in keys)

