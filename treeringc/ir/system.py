"""Stage 6: the moment-system IR, the one input of every backend.

Everything here is plain data: names, float coefficients (rounded once, from high precision), index tuples.
Backends never see SymPy rings, laws or the spec's YAML.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import mpmath
import sympy

from .._version import __version__
from ..algebra.central import (CentralAlgebra, central_closed_form, central_law_moment, central_name,
                               from_raw_polynomials, joint_central_moment, symbolic_central_law_moment,
                               to_raw_polynomials)
from ..laws.distributions import NoRunTimeClosedForm, symbolic_mixed_moment
from ..errors import SpecError
from ..frontend.expr import is_parametric, parameters_of
from ..algebra.constraints import Constraints, factors, taylor
from ..algebra.dependence import Dependence, initial_groups
from ..laws.distributions import WORKING_DIGITS
from ..laws.gaussian import JointLaw, closed_form, cov_symbol, joint_moment, mean_symbol
from ..algebra.lift import LiftedSystem
from ..laws.moment_values import DisturbanceMoments, law_is_parametric, law_moment_mp
from .runtime import EMPTY, RuntimeProgram, runtime_program
from ..algebra.treering import Completion, moment_name


@dataclass(frozen=True)
class InputAtom:
    """A run-time atom: a quantity multiplying terms of the updates, with the stage at which it is known.

    Stage "step" (per step, from the inputs): an input itself (kind "input"), or cos/sin of a linear phase
    of inputs (kind "cos"/"sin"; a phase coefficient may be scaled by a prepared atom, `scales`).
    Stage "prepare" (kind "prepared", once per call, from the parameters): its value is the output
    `a<index>` of `MomentSystem.prepare`."""

    kind: str                                   # "input", "cos", "sin" or "prepared"
    phase: Tuple[Tuple[int, float], ...]        # (input index, coefficient)
    offset: float
    text: str                                   # for comments and JSON, e.g. "cos(0.1*u_theta)"
    stage: str = "step"
    scales: Tuple[Optional[int], ...] = ()      # per phase entry: a prepared atom multiplying its coefficient
    parameters: Tuple[str, ...] = ()            # the parameters its value depends on
    formula: str = ""                           # a prepared atom's closed form, readable (for reports)
    offset_atom: Optional[int] = None           # a prepared atom added to the phase (cos(dt*u + bias))


RuntimeAtom = InputAtom


@dataclass(frozen=True)
class ParameterInfo:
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
    # coefficients (the Taylor coefficients of g at the means, treeringc/constraints.py) are expressions of the
    # args, the parameters and the means: `means` pairs each mean's symbol with its basis index.
    variance: Tuple[Tuple[object, Tuple[int, ...]], ...] = ()
    means: Tuple[Tuple[object, int], ...] = ()


@dataclass(frozen=True)
class RuntimeExponential:
    """The exact step of a moment ODE dm/dt = A(u) m + b(u) whose matrix A depends on the inputs, taken at run
    time as the action of the exponential of the augmented operator on [m; 1]: over s substeps of h = dt / s,
    m <- m + sum_{k=1..order} w_k with w_1 = h (A m + b) and w_{k+1} = h / (k + 1) A w_k (`linear` spells A(u) m,
    `forcing` b(u)). s = max(1, ceil(dt * bound(u) / theta)), where bound(u) = sum of `norm_bound` terms
    coefficient * prod |u_i|^p is an upper bound of the infinity norm of A(u) (cos/sin atoms bounded by 1), so
    ||A h|| <= theta and the truncation leaves at most theta^order / (order + 1)! e^theta of the increment.
    An input whose substep count is not finite or exceeds max_substeps gives NaN."""

    linear: Tuple[Tuple[Term, ...], ...]
    forcing: Tuple[Tuple[Term, ...], ...]
    norm_bound: Tuple[Tuple[Tuple[int, ...], float], ...]   # (power of |u_i| per input, coefficient)
    order: int = 18
    theta: float = 1.0
    max_substeps: int = 1 << 20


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
    # (treeringc/central.py), with the raw moments of the same exponents reached through to_raw/from_raw.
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
    constraints: Tuple[ConstraintMoments, ...] = ()
    # Continuous-time specs: what one step is (for docstrings), its length, and (discretise: exact) the moment
    # ODE dm/dt as terms over the same basis.
    notes: Tuple[str, ...] = ()
    time_step: Optional[float] = None
    rhs: Optional[Tuple[Tuple[Term, ...], ...]] = None
    # discretise: exact with inputs inside A: the step is a run-time exponential (`updates` then holds A(u) m)
    exponential: Optional[RuntimeExponential] = None

    @property
    def central(self) -> bool:
        return self.coordinates == "central"

    @property
    def n_moments(self) -> int:
        return len(self.moments)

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
            factors = [a.text if p == 1 else f"{a.text}^{p}"
                       for a, p in zip(self.input_atoms, term.input_powers) if p]
            factors += [self.moments[i] if self.central else f"E[{self.moments[i]}]" for i in term.factors]
            magnitude = abs(term.coefficient)
            if magnitude != 1.0 or not factors:
                factors.insert(0, _number_text(magnitude))
            parts.append(("-" if term.coefficient < 0 else "+", "*".join(factors)))
        if not parts:
            return "0"
        text = ("-" if parts[0][0] == "-" else "") + parts[0][1]
        return text + "".join(f" {sign} {body}" for sign, body in parts[1:])


def _number_text(value: float) -> str:
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def build_ir(system: LiftedSystem, completion: Completion, disturbances: DisturbanceMoments,
             constraints: Optional[Constraints] = None, dependence: Optional[Dependence] = None) -> MomentSystem:
    spec = system.spec
    names = system.names
    if spec.parameters:
        return _with_parameters(system, completion, disturbances, constraints, dependence)
    input_atoms = tuple(_input_atom(atom, spec.inputs) for atom in system.input_atoms)
    updates = tuple(_float_terms(terms) for terms in completion.updates)
    central = completion.coordinates == "central"
    initial_states, initial_factors, _ = _initial(system, completion.basis, central=central)
    return build_ir_folded(system, completion, disturbances, input_atoms, updates, initial_states, initial_factors,
                           constraints, dependence)


def build_ir_folded(system: LiftedSystem, completion: Completion, disturbances: DisturbanceMoments, input_atoms,
                    updates, initial_states, initial_factors, constraints: Optional[Constraints] = None,
                    dependence: Optional[Dependence] = None) -> MomentSystem:
    spec = system.spec
    names = system.names
    central = completion.coordinates == "central"
    laws, law_factors, groups, group_factors, default, gaussian = _initial_joint(system, completion.basis,
                                                                                 initial_states, central)
    index = {e: i for i, e in enumerate(completion.basis)}
    extra = {}
    if central:
        extra = _central_fields(system, completion, dependence, initial_factors)
        initial_factors = tuple(() if factors is None else factors for factors in initial_factors)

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
        moments=tuple((central_name if central else moment_name)(e, names) for e in completion.basis),
        exponents=completion.basis,
        input_atoms=input_atoms,
        updates=updates,
        disturbance_moments=tuple((disturbances.name(system, w),
                                   _double(v, disturbances.law_of(w), "the disturbance moment " + disturbances.name(system, w)))
                                  for w, v in completion.disturbance_moments),
        initial_states=initial_states,
        initial_factors=initial_factors,
        initial_units=laws,
        initial_unit_factors=law_factors,
        initial_groups=groups,
        initial_group_factors=group_factors,
        initial_default=default,
        gaussian_start=gaussian,
        mean_vars=tuple(names[i] for i in system.mean_vars),
        mean_index=tuple(unit(i) for i in system.mean_vars),
        covariance_vars=tuple(names[i] for i in cov),
        covariance_mean_index=tuple(unit(i) for i in cov),
        covariance_index=tuple(tuple(unit(a, b) for b in cov) for a in cov),
        constraints=_constraints(constraints, dependence, completion, names, spec.parameters),
        **extra,
    )


def _central_fields(system: LiftedSystem, completion: Completion, dependence: Dependence, initial_factors) -> dict:
    algebra = CentralAlgebra(dependence, completion.form)

    def terms(polynomials):
        return tuple(tuple(Term(float(c), (), factors) for c, factors in polynomial) for polynomial in polynomials)

    return {
        "coordinates": "central",
        "raw_moments": tuple(moment_name(e, system.names) for e in completion.basis),
        "to_raw": terms(to_raw_polynomials(completion.basis, algebra)),
        "from_raw": terms(from_raw_polynomials(completion.basis, algebra)),
    }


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


def runtime_exponential(rhs: Tuple[Tuple[Term, ...], ...], input_atoms: Tuple[InputAtom, ...],
                        n_inputs: int) -> RuntimeExponential:
    """The run-time step of dm/dt = A(u) m + b(u) (float terms `rhs`): A's rows, b's rows, and the bound
    ||A(u)||_inf <= sum_nu |u|^nu max_k (sum of |coefficient| of row k's terms whose atoms bound to |u|^nu),
    which holds by the triangle inequality with |cos|, |sin| <= 1."""
    by_power: Dict[Tuple[int, ...], Dict[int, float]] = {}
    for k, terms in enumerate(rhs):
        for term in terms:
            if not term.factors:
                continue
            powers = [0] * n_inputs
            for atom, p in zip(input_atoms, term.input_powers):
                if p and atom.kind == "input":
                    powers[atom.phase[0][0]] += p
            rows = by_power.setdefault(tuple(powers), {})
            rows[k] = rows.get(k, 0.0) + abs(term.coefficient)
    bound = tuple((powers, max(rows.values())) for powers, rows in sorted(by_power.items()))
    linear = tuple(tuple(t for t in terms if t.factors) for terms in rhs)
    forcing = tuple(tuple(t for t in terms if not t.factors) for terms in rhs)
    return RuntimeExponential(linear, forcing, bound)


def time_notes(spec, discretise: str, runtime: bool = False, central: bool = False) -> Tuple[str, ...]:
    """What `step` computes for a continuous-time spec (for docstrings and header comments)."""
    dt = repr(float(spec.time.dt))
    if discretise == "exact" and central:
        return (f"Continuous-time model (Ito SDE), discretised exactly over dt = {dt}, in central coordinates: "
                "`step` is the flow of the raw moment ODE dm/dt = A m + b(u) over one step with the inputs held "
                "constant (the matrix exponential taken at compile time to about 70 digits), composed with the "
                "conversions to and from the central state and expanded at compile time into one polynomial "
                "map of the means and central moments, whose terms carrying the large offsets cancel there.",)
    if discretise == "exact" and runtime:
        return (f"Continuous-time model (Ito SDE), discretised exactly over dt = {dt}: `step` is the flow of the "
                "moment ODE dm/dt = A(u) m + b(u) over one step with the inputs held constant. A depends on the "
                "inputs, so the exponential is applied at run time: s = max(1, ceil(dt ||A(u)||)) substeps "
                "(||A(u)|| bounded from |u|), each a Taylor sum of 18 terms of the augmented operator, whose "
                "truncation leaves at most 2.2e-17 of the substep's increment; rounding adds about s "
                "units in the last place. An input that would need more than 2^20 substeps, or is not finite, "
                "gives NaN.",)
    if discretise == "exact":
        return (f"Continuous-time model (Ito SDE), discretised exactly over dt = {dt}: `step` is the flow of the "
                "moment ODE dm/dt = A m + b(u) over one step with the inputs held constant, the matrix exponential "
                "taken at compile time to about 70 digits and rounded once to double.",)
    return (f"Continuous-time model (Ito SDE), discretised by Euler-Maruyama with dt = {dt}: `step` is exact for "
            "the discrete system x + f dt + g dW (dW ~ normal(0, dt)), which is an APPROXIMATION of the SDE whose "
            "moments are off by O(dt); use `discretise: exact` for the SDE's own moments.",)


def _constraints(constraints: Optional[Constraints], dependence, completion: Completion, names, parameters=()):
    """The constraints' E[g] and E[g^2] terms over the basis: coefficients are polynomials of the args `arg<i>`
    whose coefficients are numbers (rounded once to doubles) or expressions of the parameters `p<i>`."""
    if constraints is None:
        return ()
    index = {e: i for i, e in enumerate(completion.basis)}
    locals_ = {p.symbol: sympy.Symbol(f"p{i}", real=True) for i, p in enumerate(parameters)}
    central = completion.coordinates == "central"
    result = []
    for constraint, added in zip(constraints.constraints, constraints.added):
        symbols = tuple(sympy.Symbol(f"arg{i}", real=True) for i in range(len(constraint.arg_symbols)))
        rename = dict(zip(constraint.arg_symbols, symbols))
        rename.update(locals_)
        if central:
            mean, variance, means = _central_constraint_terms(constraint, CentralAlgebra(dependence, completion.form),
                                                              index, rename)
            result.append(ConstraintMoments(
                constraint.name, constraint.definition.condition, constraint.definition.description,
                constraint.definition.args, symbols, mean, (), tuple(central_name(e, names) for e in added),
                parameters_of(constraint.definition.violation.expr), variance, means))
            continue

        def terms(polynomial):
            out = []
            for monomial, coefficient in polynomial:
                moments = tuple(sorted(index[f] for f in factors(monomial, dependence, completion.form)))
                out.append((_float_polynomial(coefficient.xreplace(rename), symbols), moments))
            return tuple(out)

        result.append(ConstraintMoments(
            constraint.name, constraint.definition.condition, constraint.definition.description,
            constraint.definition.args, symbols, terms(constraint.violation), terms(constraint.square),
            tuple(moment_name(e, names) for e in added),
            parameters_of(constraint.definition.violation.expr)))
    return tuple(result)


def _central_constraint_terms(constraint, algebra: CentralAlgebra, index, rename):
    """E[g] and Var[g] of a constraint in central coordinates (treeringc/constraints.py gives the formulas):
    terms (coefficient, factor indices), grouped by their factors, whose coefficients are sums of Taylor
    coefficients d_gamma (and products of two) over the symbols `arg<i>`, `p<i>` and `mu<k>` (the mean in
    basis entry k); and those (mean symbol, k) pairs."""
    n = len(constraint.generators)
    means = {}
    for i, x in enumerate(constraint.generators):
        k = index.get(tuple(1 if j == i else 0 for j in range(n)))
        if k is not None:
            means[x] = sympy.Symbol(f"mu{k}", real=True)
    coefficients = [(gamma, d.xreplace(rename).xreplace(means)) for gamma, d in taylor(constraint)]
    assert not any(d.free_symbols & set(constraint.generators) for _, d in coefficients), "a mean is missing"

    def entries(alpha):
        """C[alpha] as a product of basis entries (indices), None when it is structurally zero."""
        parts = algebra.central_factors(alpha)
        return None if parts is None else tuple(sorted(index[p] for p in parts))

    mean: Dict[tuple, sympy.Expr] = {}
    for gamma, d in coefficients:
        factors_ = () if not any(gamma) else entries(gamma) if sum(gamma) >= 2 else None
        if factors_ is not None:
            mean[factors_] = mean.get(factors_, 0) + d
    variance: Dict[tuple, sympy.Expr] = {}
    support = [(gamma, d) for gamma, d in coefficients if any(gamma)]
    for a, (alpha, d_alpha) in enumerate(support):
        for beta, d_beta in support[a:]:
            weight = (1 if alpha == beta else 2) * d_alpha * d_beta
            joint = entries(tuple(x + y for x, y in zip(alpha, beta)))
            if joint is not None:
                variance[joint] = variance.get(joint, 0) + weight
            if sum(alpha) >= 2 and sum(beta) >= 2:
                left, right = entries(alpha), entries(beta)
                if left is not None and right is not None:
                    product_ = tuple(sorted(left + right))
                    variance[product_] = variance.get(product_, 0) - weight

    def terms(grouped):
        return tuple((c, f) for f, c in grouped.items() if c != 0)

    used = set().union(*[c.free_symbols for c, _ in terms(mean) + terms(variance)])
    return terms(mean), terms(variance), tuple((symbol, int(symbol.name[2:])) for symbol in
                                               sorted(means.values(), key=lambda s: int(s.name[2:])) if symbol in used)


def _float_polynomial(expr, symbols):
    """A polynomial of the args with each numeric coefficient rounded once to a float (from 60 digits);
    coefficients that depend on parameters stay expressions (the printer's program evaluates them)."""
    poly = sympy.Poly(expr, *symbols) if symbols else None
    terms = poly.terms() if poly is not None else [((), expr)]
    total = sympy.Integer(0)
    for monomial, coefficient in terms:
        power = sympy.Mul(*[s ** e for s, e in zip(symbols, monomial)])
        if coefficient.free_symbols:
            total += coefficient * power
            continue
        value = float(sympy.N(coefficient, 60))
        if value in (1.0, -1.0):
            total += power if value > 0 else -power    # no 1.0* in the printed code
        elif value:
            total += sympy.Float(value) * power
    return total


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


def _initial(system: LiftedSystem, basis, parametric: bool = False, central: bool = False):
    spec = system.spec
    outputs: List[Tuple[str, sympy.Expr]] = []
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
        law = spec.initial_law_of(name)
        kind = "angle" if name in system.angles else "poly"
        if isinstance(law, JointLaw):
            # the marginal of the joint law: the joint moment with every other state's exponent 0
            kinds, order = _joint_order(law, spec, system)
            moment = joint_central_moment if central else joint_moment
            values = tuple(float(moment(*_declared(law, order), kinds, _embed(key, name, order, kinds)))
                           for key in needed)
        elif parametric and law is not None and law_is_parametric(law):
            names_out = []
            for key in needed:
                names_out.append(f"l{len(outputs)}")
                value = (symbolic_central_law_moment(law, kind, key, name) if central
                         else _symbolic_law_moment(law, kind, key, name))
                outputs.append((names_out[-1], value))
            states.append(InitialState(name, name in system.angles, needed, _describe(law), None,
                                       tuple(names_out)))
            continue
        else:
            values = None
            if law is not None:
                moment = (lambda law_, kind_, key_: central_law_moment(law_, kind_, key_)) if central else law_moment_mp
                values = tuple(_double(moment(law, kind, key), law, _initial_name(name, kind, key)) for key in needed)
        states.append(InitialState(name, name in system.angles, needed, law.describe() if law else None, values))
    position = {name: i for i, name in enumerate(spec.state_names)}
    initial_factors = tuple(
        tuple((position[s], states[position[s]].needed.index(key)) for s, key in
              sorted(f.items(), key=lambda item: position[item[0]]))
        for f in raw_factors)
    if central:
        # A central entry of order >= 2 with one state's part of order 1 vanishes (states start independent).
        initial_factors = tuple(
            None if sum(e) > 1 and any(sum(states[i].needed[j]) == 1 for i, j in factors) else factors
            for e, factors in zip(basis, initial_factors))
    return tuple(states), initial_factors, tuple(outputs)


def _kinds(system: LiftedSystem, names) -> Tuple[str, ...]:
    return tuple("angle" if name in system.angles else "poly" for name in names)


def _joint_order(law: JointLaw, spec, system: LiftedSystem):
    """The joint law's states in declared order, and their kinds."""
    order = tuple(name for name in spec.state_names if name in law.states)
    return _kinds(system, order), order


def _declared(law: JointLaw, order):
    """The law with its states permuted from `of` order into declared order (`order`)."""
    permutation = [law.states.index(name) for name in order]
    components = tuple(type(c)(c.weight, tuple(c.mean[i] for i in permutation),
                               tuple(tuple(c.cov[i][j] for j in permutation) for i in permutation))
                       for c in law.components)
    return (JointLaw(law.name, law.family, tuple(order), components, law.location),)


def _embed(key, name, order, kinds):
    """A single state's key as a key over the states `order` (zeros elsewhere)."""
    out = []
    for other, kind in zip(order, kinds):
        width = 2 if kind == "angle" else 1
        out += list(key) if other == name else [0] * width
    return tuple(out)


def _law_gaussian(law, kinds):
    """A law as (mean, covariance) when it is a normal (a point is one with covariance 0)."""
    if isinstance(law, JointLaw):
        if law.family != "mvnormal":
            return None
        c = law.components[0]
        return tuple(float(v) for v in c.mean), tuple(tuple(float(v) for v in row) for row in c.cov)
    if law is None or law.family not in ("normal", "point"):
        return None
    if law.family == "point":
        return (float(law["value"]),), ((0.0,),)
    return (float(law["mean"]),), ((float(law["var"]),),)


def central_zero(exponents, keys) -> bool:
    """In central coordinates, whether an entry of order >= 2 whose independent factors have the keys
    `keys` vanishes: one factor of order 1 is a first central moment, 0."""
    return sum(exponents) > 1 and any(sum(key) == 1 for key in keys)


def _initial_joint(system: LiftedSystem, basis, initial_states, central: bool = False):
    """The initial moments factored over the spec's independent laws (for its own laws and points) and over
    the independent groups (for a normal start given at run time), with the closed forms of the latter. In
    central coordinates the values are means (keys of order 1) and central moments, and an entry with a
    factor of order 1 is 0 (`central_zero`)."""
    spec = system.spec
    position = {name: i for i, name in enumerate(spec.state_names)}
    groups = initial_groups(spec)
    units, unit_laws = [], []
    for name in spec.state_names:
        law = spec.initial_law_of(name)
        if isinstance(law, JointLaw):
            if name == next(n for n in spec.state_names if n in law.states):
                order = tuple(n for n in spec.state_names if n in law.states)
                units.append(order)
                unit_laws.append(_declared(law, order)[0])
        else:
            units.append((name,))
            unit_laws.append(law)

    slot = {"poly": 0, "cos": 0, "sin": 1}
    variables = system.variables

    def blank(name):
        return [0, 0] if name in system.angles else [0]

    def factorise(parts):
        """Per basis moment, its nonzero keys on each part (only its nonzero exponents are visited: a
        thousand chained states would otherwise cost basis x parts x variables)."""
        part_of = {name: u for u, names in enumerate(parts) for name in names}
        seen = [set() for _ in parts]
        rows = []
        for exponents in basis:
            touched: Dict[int, Dict[str, list]] = {}
            for var, e in zip(variables, exponents):
                u = part_of.get(var.state) if e else None
                if u is not None:
                    touched.setdefault(u, {}).setdefault(var.state, blank(var.state))[slot[var.kind]] = e
            row = []
            for u in sorted(touched):
                key = tuple(v for name in parts[u] for v in touched[u].get(name, blank(name)))
                seen[u].add(key)
                row.append((u, key))
            rows.append(row)
        needed = [tuple(sorted(keys)) for keys in seen]
        where = [{key: i for i, key in enumerate(keys)} for keys in needed]
        return needed, tuple(tuple((u, where[u][key]) for u, key in row) for row in rows)

    unit_needed, law_factors = factorise(units)
    group_needed, group_factors = factorise(groups)
    laws, exact = [], []
    for names, law, needed in zip(units, unit_laws, unit_needed):
        kinds = _kinds(system, names)
        values, outputs = None, ()
        state = initial_states[position[names[0]]]
        if state.law_outputs:          # a state's own law that depends on parameters
            assert state.needed == needed
            outputs = state.law_outputs
        elif law is not None:
            if isinstance(law, JointLaw):
                moment = joint_central_moment if central else joint_moment
                values = tuple(moment(law, kinds, key) for key in needed)
            else:
                moment = central_law_moment if central else law_moment_mp
                values = tuple(moment(law, kinds[0], key) for key in needed)
        exact.append(values)
        laws.append(InitialUnit(tuple(position[n] for n in names), law.name if isinstance(law, JointLaw) else None,
                               law.describe() if law is not None else None, needed,
                               tuple(float(v) for v in values) if values is not None else None,
                               None if outputs else _law_gaussian(law, kinds), outputs))
    group_records = []
    for names, needed in zip(groups, group_needed):
        kinds = _kinds(system, names)
        inside = tuple(u for u, unit in enumerate(units) if unit[0] in names)
        k = len(names)
        inputs = [(f"mean{i}", mean_symbol(i)) for i in range(k)]
        inputs += [(f"cov{i}_{j}", cov_symbol(i, j)) for i in range(k) for j in range(i, k)]
        form = central_closed_form if central else closed_form
        program = runtime_program(inputs, [(f"e{j}", form(kinds, key)) for j, key in enumerate(needed)])
        group_records.append(InitialGroup(tuple(position[n] for n in names), kinds, needed, inside, program))
    gaussian = _gaussian_start(spec, groups)
    default = None
    if all(exact[u] is not None for row in law_factors for u, _ in row):
        with mpmath.workdps(WORKING_DIGITS):
            default = tuple(0.0 if central and central_zero(e, [unit_needed[u][j] for u, j in row])
                            else float(mpmath.fprod([exact[u][j] for u, j in row]))
                            for e, row in zip(basis, law_factors))
    return tuple(laws), law_factors, tuple(group_records), group_factors, default, gaussian


def _gaussian_start(spec, groups) -> GaussianStart:
    """How the C and C++ normal start binds each group's closed forms: its normal states' entries of mean and
    cov, and for the other states the point (mean the value, covariance 0)."""
    joint = {name for law in spec.initial_groups for name in law.states}
    normal = tuple(name for name in spec.state_names if name in joint or not joint)
    rest = tuple(name for name in spec.state_names if name not in normal)
    where = {name: a for a, name in enumerate(normal)}
    group_of = {name: g for g, names in enumerate(groups) for name in names}
    bindings = []
    for names in groups:
        binding = []
        for i, name in enumerate(names):
            binding.append((f"mean{i}", ("mean", where[name]) if name in where else ("rest", rest.index(name))))
        for i, name in enumerate(names):
            for j, other in enumerate(names[i:], i):
                if name in where and other in where:
                    binding.append((f"cov{i}_{j}", ("cov",) + tuple(sorted((where[name], where[other])))))
                else:
                    binding.append((f"cov{i}_{j}", ("zero",)))
        bindings.append(tuple(binding))
    independent = tuple((a, b) for a in range(len(normal)) for b in range(a + 1, len(normal))
                        if group_of[normal[a]] != group_of[normal[b]])
    position = {name: i for i, name in enumerate(spec.state_names)}
    return GaussianStart(tuple(position[n] for n in normal), tuple(position[n] for n in rest), independent,
                         tuple(bindings))


def _describe(law) -> str:
    return law.describe().replace("**", "^")


def _symbolic_law_moment(law, kind: str, key, state: str) -> sympy.Expr:
    from fractions import Fraction
    try:
        if kind == "poly":
            return symbolic_mixed_moment(law, key[0])
        return symbolic_mixed_moment(law, 0, ((Fraction(1), key[0], key[1]),))
    except NoRunTimeClosedForm as exc:
        raise SpecError(law.location, f"{exc.family} initial law of '{state}': {exc.reason}, so '{exc.key}' "
                        f"cannot depend on a parameter here", "give numbers for this law") from None


# --- run-time parameters -----------------------------------------------------------------------------

def _text(expr) -> str:
    return str(expr).replace("**", "^")


def _with_parameters(system: LiftedSystem, completion: Completion, disturbances: DisturbanceMoments,
                     constraints: Optional[Constraints], dependence: Optional[Dependence]):
    """The IR of a spec with parameters: parameter-dependent coefficients and disturbance moments become
    prepared atoms, computed by the `prepare` program; everything else is folded as without parameters."""
    spec = system.spec
    parameters = spec.parameters
    inputs = [(f"p{i}", p.symbol) for i, p in enumerate(parameters)]
    position = {p.name: i for i, p in enumerate(parameters)}
    atoms: List[InputAtom] = []
    values: List[Tuple[str, sympy.Expr]] = []
    known: Dict[str, int] = {}

    def prepared(value, text) -> int:
        """The prepared atom of value `value` (one per distinct expression)."""
        key = sympy.srepr(value)
        if key in known:
            return known[key]
        j = known[key] = len(atoms)
        atoms.append(InputAtom("prepared", (), 0.0, text, "prepare", (), parameters_of(value), _text(value)))
        values.append((f"a{j}", value))
        return j

    n_inputs = len(system.input_atoms)
    atoms += [None] * n_inputs        # the step atoms keep their places: inputs first, as without parameters
    for j, atom in enumerate(system.input_atoms):
        scales = []
        phase = []
        for i, c in atom.phase:
            if is_parametric(c):
                scales.append(prepared(c, _text(c)))
                phase.append((i, 1.0))
            else:
                scales.append(None)
                phase.append((i, float(c)))
        offset = sympy.sympify(atom.offset)
        parametric_offset = sympy.Add(*[t for t in sympy.Add.make_args(offset) if is_parametric(t)])
        offset_atom = prepared(parametric_offset, _text(parametric_offset)) if parametric_offset != 0 else None
        offset = offset - parametric_offset
        base = None
        if offset_atom is None and not any(s is not None for s in scales):
            base = _input_atom(atom, spec.inputs)
        if base is None:
            parts = [(spec.inputs[i] if c == 1.0 else f"{c!r}*{spec.inputs[i]}") if scale is None
                     else f"({atoms[scale].text})*{spec.inputs[i]}" for (i, c), scale in zip(phase, scales)]
            if offset:
                parts.append(repr(float(offset)))
            if offset_atom is not None:
                parts.append(atoms[offset_atom].text)
            uses = [s for s in scales if s is not None] + ([offset_atom] if offset_atom is not None else [])
            base = InputAtom(atom.kind, tuple(phase), float(offset), f"{atom.kind}({' + '.join(parts)})", "step",
                             tuple(scales), tuple(sorted({p for s in uses for p in atoms[s].parameters})),
                             offset_atom=offset_atom)
        atoms[j] = base
    # What multiplies a term at run time besides the step atoms: parameter coefficients of the lift and
    # disturbance moments of parametric laws, each (value, text).
    lifted = [(a.value, _text(a.value)) for a in system.parameter_atoms]
    moments = [(m.value, m.name) for m in completion.runtime_moments]
    central = completion.coordinates == "central"
    updates = [_parametric_terms(terms, n_inputs, lifted, moments, prepared, central)
               for terms in completion.updates]
    n_atoms = len(atoms)
    updates = tuple(tuple(Term(t.coefficient, t.input_powers + (0,) * (n_atoms - len(t.input_powers)), t.factors)
                          for t in terms) for terms in updates)
    checks, check_values = [], []
    for owner, laws in (("disturbance", spec.disturbances), ("initial", spec.initial)):
        for _, law in laws:
            for key, value, relation, message in law.checks:
                k = len(check_values)
                check_values.append((f"k{k}", value))
                first = min(position[name] for name in parameters_of(value))
                checks.append(ParameterCheck(f"k{k}", relation, first, message))
    initial_states, initial_factors, initial_outputs = _initial(system, completion.basis, parametric=True,
                                                                central=completion.coordinates == "central")
    base = build_ir_folded(system, completion, disturbances, tuple(atoms), tuple(updates), initial_states,
                           initial_factors, constraints, dependence)
    return _replace(base, parameters=tuple(ParameterInfo(p.name, float(p.default), p.description)
                                           for p in parameters),
                    checks=runtime_program(inputs, check_values, "s"),
                    parameter_checks=tuple(checks),
                    prepare=runtime_program(inputs, values),
                    initial_laws=runtime_program(inputs, initial_outputs, "r"))


def _parametric_terms(terms, n_inputs: int, lifted, moments, prepared, central: bool = False) -> List[Term]:
    """The terms of one update with parameter-dependent factors merged: the terms that share their step atoms
    and moments make one term whose coefficient is one prepared atom (sum of coefficient x parameter factors),
    so that the step does the arithmetic of the folded system. A lone term times a single parameter factor
    keeps it as its atom (2.0 * dt * E[v]), and terms without parameter factors stay folded."""
    groups: Dict[tuple, list] = {}
    for term in terms:
        factors = [(lifted[k], p) for k, p in enumerate(term.input_powers[n_inputs:]) if p]
        factors += [(moments[r], 1) for r in term.runtime_moments]
        groups.setdefault((term.input_powers[:n_inputs], term.factors), []).append((term.coefficient, factors))
    result = []
    for (step_powers, moment_factors), members in groups.items():
        if len(members) == 1 and len(members[0][1]) <= 1 and all(p == 1 for _, p in members[0][1]):
            coefficient, factors = members[0]
            value = float(coefficient)
            if value == 0.0:
                continue
            powers = list(step_powers)
            for (expr, text), _ in factors:
                j = prepared(expr, text)
                powers += [0] * (j + 1 - len(powers))
                powers[j] += 1
            result.append(Term(value, tuple(powers), moment_factors))
            continue
        expr = sympy.Add(*[_exact_or_float(coefficient) * sympy.Mul(*[value ** p for (value, _), p in factors])
                           for coefficient, factors in members])
        if central:
            expr = _cancelled(expr)
        if expr == 0:
            continue
        text = " + ".join("*".join(([] if float(c) == 1.0 else [repr(float(c))])
                                   + [t if p == 1 else f"{t}^{p}" for (_, t), p in factors]) for c, factors in members)
        j = prepared(expr, text)
        powers = list(step_powers) + [0] * (j + 1 - len(step_powers))
        powers[j] = 1
        result.append(Term(1.0, tuple(powers), moment_factors))
    return result


def _cancelled(expr: sympy.Expr) -> sympy.Expr:
    """A merged central-form coefficient with its cancellations done exactly: the subtracted means make
    sums such as E[w^2] - E[w]^2 of a parametric law ((mu^2 + s^2) - mu^2 for a normal, k (k + 1) theta^2 -
    k^2 theta^2 for a gamma), which expand to s^2 and k theta^2 instead of cancelling in floating point.
    Rational functions of the parameters with exact coefficients are expanded (not factored: one fraction over
    a common denominator would mix the independent disturbances' terms); anything else (exp, cos, rounded
    numbers) is kept."""
    symbols = sorted(expr.free_symbols, key=str)
    if not symbols or expr.has(sympy.Float) or not expr.is_rational_function(*symbols):
        return expr
    return sympy.expand(expr)


def _exact_or_float(value) -> sympy.Expr:
    """A folded coefficient for a run-time program: an integer stays exact (1, -2), others keep 30 digits."""
    return sympy.Integer(int(value)) if value == int(value) else sympy.Float(value, 30)


def _replace(system, **changes):
    from dataclasses import replace
    return replace(system, **changes)
