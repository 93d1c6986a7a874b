"""Stage 2: lift trigonometric states and turn every update into a polynomial over a sparse ring.

A state that appears inside cos/sin is an angle; it is replaced by the pair cos(theta), sin(theta) and the
updates come from e^{i arg} = prod e^{i n_k theta_k} * prod e^{i a_j w_j} * e^{i (b.u + c)}. Cosines and
sines of disturbances, of input phases and of constants become ring generators ("atoms"); numbers that are
not rational (pi, cos(1/10)) become constant atoms whose values are folded in when the IR is built.
"""
from __future__ import annotations

import re
import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Dict, List, Optional, Tuple

import sympy
from sympy.polys.rings import PolyRing, ring as make_ring
from sympy.polys.domains import QQ

from .. import budget
from ..errors import Location, NoClosureError, SpecError
from ..frontend.expr import Parameter, decide_sign, is_parametric
from ..frontend.spec import Located, Spec
from .ring_terms import _multiply, _power_pair, _sparse_terms, _to_element  # noqa: F401 - constraints reads the pair helpers
from .smooth import SmoothCoefficient, SmoothExpander, mean_symbol
from .taylor import centred_label, increment_degree, is_increment_term, taylor_pair, truncation_label


@dataclass(frozen=True)
class LiftedVar:
    name: str        # canonical: "x", "cos(theta)", "sin(theta)"
    state: str       # the declared state it comes from
    kind: str        # "poly", "cos" or "sin"


@dataclass(frozen=True)
class DisturbanceAtom:
    disturbance: str
    kind: str        # "pow" (w itself), "cos" or "sin" (of freq * w)
    # a Fraction, or a SymPy expression of parameters (theta + sigma*w: the frequency of w is sigma)
    freq: object = Fraction(1)

    @property
    def name(self) -> str:
        if self.kind == "pow":
            return self.disturbance
        if isinstance(self.freq, Fraction):
            arg = self.disturbance if self.freq == 1 else f"{_fraction_text(self.freq)}*{self.disturbance}"
        else:
            text = _show(self.freq)
            arg = f"({text})*{self.disturbance}" if isinstance(self.freq, sympy.Add) else f"{text}*{self.disturbance}"
        return f"{self.kind}({arg})"


@dataclass(frozen=True)
class InputAtom:
    """A ring generator whose value is known when the step runs. "input": an input itself; "cos"/"sin" of a
    linear phase of inputs (`phase`, `offset`); with `expr` (a run-time coefficient: an expression of inputs,
    parameters and constants that is not a linear phase, e.g. dt*speed*kappa or tan(delta)), "cos"/"sin"
    of it or its "value" itself."""

    kind: str                                  # "input", "cos", "sin" or "value"
    phase: Tuple[Tuple[int, sympy.Expr], ...]  # (input index, coefficient): the input itself or the trig phase
    offset: sympy.Expr = sympy.Integer(0)
    expr: Optional[sympy.Expr] = None          # a computed atom's run-time coefficient


@dataclass(frozen=True)
class ConstantAtom:
    value: sympy.Expr


@dataclass(frozen=True)
class ParameterAtom:
    """A coefficient that depends on run-time parameters (dt, 1 - dt*k, cos(phi)): a ring generator whose
    value the generated code computes once per call from the parameters."""

    value: sympy.Expr


@dataclass(frozen=True)
class MomentRequest:
    exponents: Tuple[int, ...]
    location: Location


@dataclass(frozen=True)
class LiftedSystem:
    spec: Spec
    variables: Tuple[LiftedVar, ...]
    angles: Tuple[str, ...]
    disturbance_atoms: Tuple[DisturbanceAtom, ...]
    input_atoms: Tuple[InputAtom, ...]
    constant_atoms: Tuple[ConstantAtom, ...]
    ring: PolyRing
    updates: Tuple[object, ...]          # one PolyElement per lifted variable
    requests: Tuple[MomentRequest, ...]  # the spec's moments, then those the outputs need
    mean_vars: Tuple[int, ...]
    covariance_vars: Tuple[int, ...]
    # ring generators after the constant atoms: parameter-dependent coefficients
    parameter_atoms: Tuple[ParameterAtom, ...] = ()
    # an approximate closure's Taylor truncations of random angle increments (algebra/taylor.py) and of smooth
    # functions of random states about the running mean (algebra/smooth.py), as labels
    truncations: Tuple[str, ...] = ()
    # the coefficients of those about the running mean: ring generators after the parameter atoms, then one mean
    # generator per lifted variable (none at all without them)
    smooth: Tuple[SmoothCoefficient, ...] = ()

    @property
    def smooth_generators(self) -> int:
        """How many generators end the ring for the expansions about the running mean (coefficients, means)."""
        return len(self.smooth) + len(self.variables) if self.smooth else 0

    @property
    def names(self) -> Tuple[str, ...]:
        return tuple(v.name for v in self.variables)


def _fraction_text(value: Fraction) -> str:
    return str(value.numerator) if value.denominator == 1 else f"{value.numerator}/{value.denominator}"


def _sort_key(expr) -> str:
    return sympy.srepr(expr)


class _Lifter:
    def __init__(self, spec: Spec, deadline: Optional[float] = None):
        self.spec = spec
        self.deadline = deadline
        self.sym = {name: spec.symbol(name) for name in spec.state_names + spec.inputs + spec.disturbance_names}
        self.states = spec.state_names
        self.input_index = {name: i for i, name in enumerate(spec.inputs)}
        self.disturbances = set(spec.disturbance_names)
        # what is random in an expression; everything else (inputs, parameters, constants) is a run-time
        # coefficient, a known number when the step runs
        self.random = set(self.states) | self.disturbances | {w for w, _ in (spec.time.wiener if spec.time else ())}
        self.input_names = set(spec.inputs)
        self.dist_atoms: Dict[DisturbanceAtom, sympy.Symbol] = {}
        self.input_atoms: Dict[InputAtom, sympy.Symbol] = {}
        # an approximate closure expands random angle increments (None: exact, which refuses them)
        self.taylor_degree = increment_degree(spec.closure) if spec.closure is not None else None
        self.truncations: List[str] = []
        self.smooth: Optional[SmoothExpander] = None      # made once the angles are known (lift)

    # --- angle detection -------------------------------------------------------------------------
    def find_angles(self) -> Tuple[str, ...]:
        return self.angles_in([(s.update, f"the update of '{s.name}'", s.name) for s in self.spec.states])

    def angles_in(self, items) -> Tuple[str, ...]:
        """States inside cos/sin of the (located, where, owner) expressions; an owner angle's own update
        may hold it polynomially (owner None: nowhere)."""
        inside = set()
        for located, where, _ in items:
            for call in sorted(located.expr.atoms(sympy.cos, sympy.sin), key=_sort_key):
                if call.args[0].atoms(sympy.cos, sympy.sin):
                    raise SpecError(located.location, f"nested trigonometric call '{_show(call)}' "
                                    f"in {where} cannot be lifted")
                inside |= {s.name for s in call.args[0].free_symbols if s.name in self.states}
        angles = tuple(name for name in self.states if name in inside)
        for located, where, owner in items:
            polynomial_part = located.expr.replace(
                lambda e: isinstance(e, (sympy.cos, sympy.sin)), lambda e: sympy.Integer(0))
            if owner in angles:
                continue
            for name in angles:
                if self.sym[name] in polynomial_part.free_symbols:
                    raise SpecError(located.location,
                                    f"state '{name}' appears inside cos/sin and also polynomially in {where}",
                                    "an angle may only appear inside cos(...) and sin(...)")
        return angles

    # --- trigonometric expansion -------------------------------------------------------------------
    def phase_pair(self, arg: sympy.Expr, angles, located: Located, what: str, shown: Optional[sympy.Expr] = None):
        """(cos(arg), sin(arg)) as polynomials in lifted variables and atoms. `arg` is an integer combination
        of angles, plus disturbances times run-time frequencies, plus a run-time phase (any expression of
        inputs, parameters and constants): cos(theta + dt*v*kappa) = cos(theta) cos(c) - sin(theta) sin(c).
        `shown`: the argument as written, before smooth functions of states were expanded (for the label)."""
        arg = sympy.expand(arg)
        coefficients: Dict[str, sympy.Expr] = {}
        offset = increment = sympy.Integer(0)
        for term in sympy.Add.make_args(arg):
            symbols = sorted((s for s in term.free_symbols if s.name in self.random), key=str)
            if not symbols:     # a coefficient of an expansion about the running mean is random too
                if self.smooth is not None and self.smooth.reads(term):
                    increment += term
                else:
                    offset += term
                continue
            if self.taylor_degree is not None and is_increment_term(term, symbols, angles, self.states):
                increment += term
                continue
            if len(symbols) > 1 or not term.is_polynomial(symbols[0]) or sympy.degree(term, symbols[0]) != 1:
                raise self.nonlinear(located, what, term)
            name = symbols[0].name
            coefficients[name] = coefficients.get(name, 0) + term / symbols[0]
        offset, input_phase, computed = self.split_phase(offset)
        # a parameter in the offset (cos(theta + phi)) is split off: cos(a + phi) = cos a cos phi - sin a sin phi
        parametric_offset = sympy.Add(*[t for t in sympy.Add.make_args(offset) if is_parametric(t)])
        offset = offset - parametric_offset
        pair = (sympy.Integer(1), sympy.Integer(0))
        for name in self.states + tuple(sorted(self.disturbances)):
            if name not in coefficients or coefficients[name] == 0:
                continue
            coefficient = sympy.expand(coefficients[name])
            if name in self.states:
                if coefficient.free_symbols:
                    kind = ("run-time coefficient" if any(s.name in self.input_names for s in coefficient.free_symbols)
                            else "parameter expression")
                    raise SpecError(located.location, f"angle '{name}' appears in {what} multiplied by the "
                                    f"{kind} {_show(coefficient)}",
                                    "angles may only be combined with integer multiples; a run-time rate belongs "
                                    f"in the increment ({name} + dt*u), not in the multiple of {name}")
                if name not in angles:
                    raise _driven_by_polynomial_state(located, name, what)
                if not coefficient.is_Integer:
                    raise SpecError(located.location, f"angle '{name}' appears in {what} with the non-integer "
                                    f"multiple {coefficient}", "angles may only be combined with integer multiples")
                pair = _multiply(pair, _power_pair((self.sym[f"\0cos:{name}"], self.sym[f"\0sin:{name}"]),
                                                   int(coefficient)))
            else:
                if coefficient.free_symbols:
                    # the frequency is a run-time value (sigma*w, dt*speed*w): its sign is fixed by the
                    # expression's form; E[cos(c w)] is the characteristic function of w at c, at run time
                    negative = coefficient.could_extract_minus_sign()
                    freq = -coefficient if negative else coefficient
                    cos_atom = self.dist_atom(DisturbanceAtom(name, "cos", freq))
                    sin_atom = self.dist_atom(DisturbanceAtom(name, "sin", freq))
                    pair = _multiply(pair, (cos_atom, -sin_atom if negative else sin_atom))
                    continue
                if not coefficient.is_Rational:
                    raise SpecError(located.location, f"disturbance '{name}' appears in {what} with the "
                                    f"irrational frequency {coefficient}", "frequencies of disturbances must be rational")
                freq = Fraction(int(coefficient.p), int(coefficient.q))
                cos_atom = self.dist_atom(DisturbanceAtom(name, "cos", abs(freq)))
                sin_atom = self.dist_atom(DisturbanceAtom(name, "sin", abs(freq)))
                pair = _multiply(pair, (cos_atom, sin_atom if freq > 0 else -sin_atom))
        if computed is not None:
            # the whole run-time phase, computed once per step: cos(c) and sin(c) are atoms
            phase = computed + offset + parametric_offset
            cos_atom = self.input_atom(InputAtom("cos", (), sympy.Integer(0), phase))
            sin_atom = self.input_atom(InputAtom("sin", (), sympy.Integer(0), phase))
            pair = _multiply(pair, (cos_atom, sin_atom))
        elif input_phase:
            first = input_phase[0][1]
            sign = (-1 if first.could_extract_minus_sign() else 1) if is_parametric(first) else \
                (1 if decide_sign(first) > 0 else -1)
            phase = tuple((i, sign * c) for i, c in input_phase)
            # a parametric offset stays inside the input atom: cos(dt*u + bias), computed per step
            cos_atom = self.input_atom(InputAtom("cos", phase, sign * (offset + parametric_offset)))
            sin_atom = self.input_atom(InputAtom("sin", phase, sign * (offset + parametric_offset)))
            pair = _multiply(pair, (cos_atom, sign * sin_atom))
            parametric_offset = sympy.Integer(0)
        elif offset != 0:
            pair = _multiply(pair, (sympy.cos(offset), sympy.sin(offset)))
        if parametric_offset != 0 and computed is None:
            pair = _multiply(pair, (sympy.cos(parametric_offset), sympy.sin(parametric_offset)))
        if increment != 0:      # a random increment, truncated (an approximate closure's Taylor polynomials)
            written = increment
            if shown is not None and shown != arg:     # tan(delta) as written, not its expansion
                written = sympy.Add(*[t for t in sympy.Add.make_args(sympy.expand(shown))
                                      if {s.name for s in t.free_symbols} & (set(self.states) - set(angles))])
            random_part = self.computed_values(increment)
            if self.smooth is not None and self.smooth.centres(random_part):
                # about the running mean: cos/sin(r(mu)) are derived moments, the series is in r - r(mu)
                cos_mean, sin_mean, deviation, shown_mean = self.smooth.centre(random_part)
                self.truncations.append(centred_label(written, shown_mean, self.taylor_degree, what))
                pair = _multiply(pair, (cos_mean, sin_mean))
                random_part = deviation
            else:
                self.truncations.append(truncation_label(written, self.taylor_degree, what))
            pair = _multiply(pair, taylor_pair(random_part, self.taylor_degree))
        return sympy.expand(pair[0]), sympy.expand(pair[1])

    def split_phase(self, offset: sympy.Expr):
        """The run-time part of a cos/sin argument as (what depends on no input, the linear phase of inputs
        [(input index, coefficient free of inputs)], or None when the inputs enter otherwise: the input part
        that then makes one computed atom)."""
        rest, linear, other = sympy.Integer(0), {}, sympy.Integer(0)
        for term in sympy.Add.make_args(offset):
            inputs = [s for s in term.free_symbols if s.name in self.input_names]
            if not inputs:
                rest += term
            elif (len(inputs) == 1 and term.is_polynomial(inputs[0]) and sympy.degree(term, inputs[0]) == 1
                  and not (term / inputs[0]).has(sympy.cos, sympy.sin)):
                name = inputs[0].name
                linear[name] = linear.get(name, 0) + term / inputs[0]
            else:
                other += term
        if other != 0:
            return rest, [], other + sum((c * self.sym[n] for n, c in linear.items()), sympy.Integer(0))
        phase = [(self.input_index[name], sympy.expand(linear[name])) for name in self.spec.inputs
                 if name in linear and sympy.expand(linear[name]) != 0]
        return rest, phase, None

    def nonlinear(self, located: Located, what: str, term) -> SpecError:
        random = sorted(s.name for s in term.free_symbols if s.name in self.random)
        angle_rate = [n for n in random if n in self.states]
        hint = ("arguments of cos/sin must be integer combinations of angle states, plus disturbances times "
                "run-time coefficients, plus any expression of inputs, parameters and constants")
        if angle_rate:
            hint += (f"; here '{_show(term)}' multiplies random quantities ({', '.join(random)}): make the rate an "
                     "input (theta + dt*u) if it is commanded or measured, or, if it must stay a random state, the "
                     "model has no finite exact closure")
        return SpecError(located.location, f"{what} is not liftable: offending term '{_show(term)}'", hint)

    def dist_atom(self, atom: DisturbanceAtom) -> sympy.Symbol:
        return self.dist_atoms.setdefault(atom, sympy.Symbol(f"\0d{len(self.dist_atoms)}"))

    def input_atom(self, atom: InputAtom) -> sympy.Symbol:
        return self.input_atoms.setdefault(atom, sympy.Symbol(f"\0u{len(self.input_atoms)}"))

    def replace_trig(self, located: Located, angles, owner: str) -> sympy.Expr:
        def lift(call):
            what = f"{_show(call)} in the update of '{owner}'"
            argument = self.expand_smooth(call.args[0], located, what)
            cos_part, sin_part = self.phase_pair(argument, angles, located, what, call.args[0])
            return cos_part if isinstance(call, sympy.cos) else sin_part
        expr = self.computed_values(located.expr)
        for call in sorted(expr.atoms(sympy.cos, sympy.sin), key=_sort_key):
            expr = expr.xreplace({call: lift(call)})
        return self.expand_smooth(expr, located, f"the update of '{owner}'")

    def expand_smooth(self, expr: sympy.Expr, located: Located, where: str) -> sympy.Expr:
        """Smooth calls of random states as Taylor polynomials about the running mean (an approximate closure:
        algebra/smooth.py); unchanged without one."""
        return expr if self.smooth is None else self.smooth.expand(expr, located, where)

    def computed_values(self, expr: sympy.Expr) -> sympy.Expr:
        """`expr` with every run-time coefficient that reads an input and is not a polynomial in the inputs
        (tan(delta), sqrt(u), u^1.5, 1/u; not cos/sin, which lift) replaced by a computed atom: the ring then
        sees a generator whose value the step computes once. Coefficients of parameters alone stay (they
        become prepared atoms in to_ring)."""
        if expr.is_Atom or not any(s.name in self.input_names for s in expr.free_symbols):
            return expr
        runtime = not any(s.name in self.random for s in expr.free_symbols)
        if runtime and not isinstance(expr, (sympy.cos, sympy.sin)) and (
                isinstance(expr, (sympy.Function, sympy.Min, sympy.Max))
                or (expr.is_Pow and not (expr.exp.is_Integer and expr.exp > 0))):
            return self.input_atom(InputAtom("value", (), sympy.Integer(0), expr))
        return expr.func(*[self.computed_values(arg) for arg in expr.args])

    # --- the whole system --------------------------------------------------------------------------
    def lifted_variables(self, angles) -> List[LiftedVar]:
        variables: List[LiftedVar] = []
        for name in self.states:
            if name in angles:
                variables += [LiftedVar(f"cos({name})", name, "cos"), LiftedVar(f"sin({name})", name, "sin")]
                self.sym[f"\0cos:{name}"] = sympy.Symbol(f"\0cos:{name}")
                self.sym[f"\0sin:{name}"] = sympy.Symbol(f"\0sin:{name}")
            else:
                variables.append(LiftedVar(name, name, "poly"))
        return variables

    def variable_symbols(self, variables) -> List[sympy.Symbol]:
        return [self.sym[f"\0{v.kind}:{v.state}"] if v.kind != "poly" else self.sym[v.name] for v in variables]

    def input_list(self):
        """(atom, symbol) of every run-time quantity: the inputs, then cos/sin of input phases."""
        atoms = [(InputAtom("input", ((i, sympy.Integer(1)),)), self.sym[name])
                 for i, name in enumerate(self.spec.inputs)]
        return atoms + sorted(self.input_atoms.items(), key=lambda item: _sort_key(
            (item[0].kind, item[0].phase, item[0].offset)))

    def lift_sde(self) -> "LiftedSDE":
        """The drift and diffusion of a continuous-time spec as polynomials in the lifted variables."""
        items = []
        for state in self.spec.states:
            if state.drift is not None:
                items.append((state.drift, f"the drift of '{state.name}'", None))
            items += [(located, f"the diffusion of '{state.name}' on {w}", None) for w, located in state.diffusion]
        angles = self.angles_in(items)
        variables = self.lifted_variables(angles)
        wiener = tuple(name for name, _ in self.spec.time.wiener)
        expressions = []
        for state in self.spec.states:
            expressions.append(self.replace_trig(state.drift, angles, state.name) if state.drift is not None
                               else sympy.Integer(0))
            by_process = {w: located for w, located in state.diffusion}
            expressions += [self.replace_trig(by_process[w], angles, state.name) if w in by_process
                            else sympy.Integer(0) for w in wiener]
        input_list = self.input_list()
        generator_symbols = self.variable_symbols(variables) + [s for _, s in input_list]
        # a coefficient that reads parameters is a parameter atom, as in the discrete lift: with one inside A,
        # the step is the run-time exponential (treeringc.ir.continuous)
        constant_atoms, parameter_atoms, polys = self.to_ring(expressions, generator_symbols)
        n_gens = len(generator_symbols) + len(constant_atoms) + len(parameter_atoms)
        ring = make_ring([f"g{i}" for i in range(n_gens)], QQ)[0]
        elements = [_to_element(ring, terms) for terms in polys]
        width = 1 + len(wiener)
        drift = tuple(elements[k * width] for k in range(len(self.states)))
        diffusion = tuple(tuple(elements[k * width + 1: (k + 1) * width]) for k in range(len(self.states)))
        requests, mean_vars, cov_vars = _requests(self.spec, variables, angles, self.sym)
        lifted = LiftedSystem(self.spec, tuple(variables), angles, (), tuple(a for a, _ in input_list),
                              tuple(constant_atoms), ring, (), requests, mean_vars, cov_vars, tuple(parameter_atoms))
        return LiftedSDE(lifted, wiener, drift, diffusion)

    def lift(self) -> LiftedSystem:
        angles = self.find_angles()
        variables = self.lifted_variables(angles)
        if self.taylor_degree is not None:
            self.smooth = SmoothExpander(self.taylor_degree, {n: self.sym[n] for n in self.states if n not in angles},
                                         angles, self.random, _show)
        updates = []
        for state in self.spec.states:
            budget.check(f"lifting the update of '{state.name}'", state.update.location)   # a compile's clock
            if self.deadline is not None and time.monotonic() > self.deadline:              # a caller's own
                raise NoClosureError(state.update.location, f"lifting the model did not finish within the time "
                                     f"budget (stopped before the update of '{state.name}')",
                                     "raise the limit with --max-seconds")
            if state.name in angles:
                what = f"the update of angle state '{state.name}'"
                update = self.expand_smooth(state.update.expr, state.update, what)
                cos_part, sin_part = self.phase_pair(update, angles, state.update, what, state.update.expr)
                updates += [cos_part, sin_part]
            else:
                updates.append(self.replace_trig(state.update, angles, state.name))

        var_symbols = self.variable_symbols(variables)
        input_list = self.input_list()
        substitutions = {self.sym[d]: self.dist_atom(DisturbanceAtom(d, "pow")) for d in sorted(self.disturbances)}
        updates = [u.xreplace(substitutions) for u in updates]
        dist_atoms = self.ordered_dist_atoms(updates)
        generator_symbols = var_symbols + [self.dist_atoms[a] for a in dist_atoms] + [s for _, s in input_list]
        smooth = self.smooth.coefficients if self.smooth is not None else []
        # the expansions' coefficients and the means of every lifted variable end the ring (algebra/smooth.py)
        tail = self.smooth.symbols + [mean_symbol(v.name) for v in variables] if smooth else []
        constant_atoms, parameter_atoms, polys = self.to_ring(updates, generator_symbols, tail)
        n_gens = len(generator_symbols) + len(constant_atoms) + len(parameter_atoms) + len(tail)
        ring = make_ring([f"g{i}" for i in range(n_gens)], QQ)[0]
        ring_updates = tuple(_to_element(ring, terms) for terms in polys)
        requests, mean_vars, cov_vars = _requests(self.spec, variables, angles, self.sym)
        return LiftedSystem(self.spec, tuple(variables), angles, tuple(dist_atoms),
                            tuple(a for a, _ in input_list), tuple(constant_atoms), ring, ring_updates,
                            requests, mean_vars, cov_vars, tuple(parameter_atoms),
                            tuple(self.truncations) + tuple(self.smooth.labels if smooth else ()), tuple(smooth))

    def ordered_dist_atoms(self, updates) -> List[DisturbanceAtom]:
        used = set()
        for update in updates:
            used |= update.free_symbols
        order = {name: i for i, name in enumerate(self.spec.disturbance_names)}
        atoms = [a for a, s in self.dist_atoms.items() if s in used]
        return sorted(atoms, key=lambda a: (order[a.disturbance], a.kind != "pow", not isinstance(a.freq, Fraction),
                                            a.freq if isinstance(a.freq, Fraction) else _sort_key(a.freq), a.kind))

    def to_ring(self, updates, generators, tail=()):
        """Exact terms of each update; non-rational coefficients become constant atoms, coefficients that
        depend on parameters parameter atoms (a rational factor is kept: 2*dt is 2 times the atom dt).

        Read straight off the expanded expression (sparse): sympy.Poly's dense recursive representation costs
        O(generators) per update and recurses once per generator (RecursionError at ~1000 states)."""
        constants: Dict[str, Tuple[int, ConstantAtom]] = {}
        parametric: Dict[str, Tuple[int, ParameterAtom]] = {}
        polys = []
        n = len(generators) + len(tail)
        position = {g: i for i, g in enumerate(list(generators) + list(tail))}
        for update in updates:
            budget.check("collecting the terms of the updates")
            converted = []
            for monomial, coefficient in _sparse_terms(update, position, n):
                if coefficient.is_Rational:
                    converted.append((monomial, None, coefficient))
                elif is_parametric(coefficient):
                    rational, rest = sympy.factor_terms(coefficient).as_coeff_Mul()
                    key = _sort_key(rest)
                    if key not in parametric:
                        parametric[key] = (len(parametric), ParameterAtom(rest))
                    converted.append((monomial, ("parameter", parametric[key][0]), rational))
                else:
                    key = _sort_key(coefficient)
                    if key not in constants:
                        constants[key] = (len(constants), ConstantAtom(coefficient))
                    converted.append((monomial, ("constant", constants[key][0]), sympy.Integer(1)))
            polys.append((n, converted))
        atoms = [atom for _, atom in sorted(constants.values(), key=lambda item: item[0])]
        parameter_atoms = [atom for _, atom in sorted(parametric.values(), key=lambda item: item[0])]
        return atoms, parameter_atoms, [(n, len(atoms), len(parameter_atoms), terms, len(tail)) for n, terms in polys]


def _driven_by_polynomial_state(located: Located, name: str, what: str) -> SpecError:
    """theta: theta + omega with omega: omega - sin(theta) (the pendulum): the caret on the state."""
    found = re.search(rf"(?<![A-Za-z0-9_]){re.escape(name)}(?![A-Za-z0-9_])", located.text)
    where = located.at(found.start()) if found else located.location
    return SpecError(where, f"'{name}' is a polynomial state inside {what}: an angle or a cos/sin driven by a "
                     f"polynomial state is outside exact moment closure",
                     f"E[cos(...)] would need E[cos(k*{name})] and E[{name}^j*cos(k*{name})] for ever more k, "
                     f"which no finite set of moments holds; exact closure needs angles driven only by angles, "
                     f"disturbances and inputs (theta: theta + w, or theta + u)")


def _show(expr) -> str:
    return str(expr).replace("**", "^")


def _requests(spec: Spec, variables, angles, sym):
    bases = {}
    for i, v in enumerate(variables):
        state = sym[v.state]
        bases[{"poly": state, "cos": sympy.cos(state), "sin": sympy.sin(state)}[v.kind]] = i

    def exponents(item: Located) -> Tuple[int, ...]:
        result = [0] * len(variables)
        if item.expr == 1 or item.expr.is_Number:
            raise SpecError(item.location, f"'{item.text}' is not a moment: give a product of state variables")
        for factor in sympy.Mul.make_args(item.expr):
            base, power = factor.as_base_exp()
            if base in bases and power.is_Integer and power > 0:
                result[bases[base]] += int(power)
                continue
            if isinstance(base, sympy.Symbol) and base.name in angles:
                raise SpecError(item.location, f"'{base.name}' is an angle: moments use cos({base.name}) "
                                f"and sin({base.name})")
            raise SpecError(item.location, f"'{item.text}' is not a monomial of the states",
                            "write a product of powers such as x^2*y or x*cos(theta)")
        return tuple(result)

    def single(item: Located) -> int:
        e = exponents(item)
        if sum(e) != 1:
            raise SpecError(item.location, f"'{item.text}' must be a single state variable")
        return e.index(1)

    requests = [MomentRequest(exponents(item), item.location) for item in spec.moments]
    mean_vars = tuple(single(item) for item in spec.outputs.mean)
    cov_vars = tuple(single(item) for item in spec.outputs.covariance)
    location = spec.location
    for i in mean_vars + cov_vars:
        e = [0] * len(variables)
        e[i] = 1
        requests.append(MomentRequest(tuple(e), location))
    for a in range(len(cov_vars)):
        for b in range(a, len(cov_vars)):
            e = [0] * len(variables)
            e[cov_vars[a]] += 1
            e[cov_vars[b]] += 1
            requests.append(MomentRequest(tuple(e), location))
    return tuple(requests), mean_vars, cov_vars


def lift(spec: Spec, deadline: Optional[float] = None) -> LiftedSystem:
    """`deadline` (time.monotonic()): give up (NoClosureError) once it has passed."""
    return _Lifter(spec, deadline).lift()


@dataclass(frozen=True)
class LiftedSDE:
    """dX_i = drift_i dt + sum_k diffusion_i[k] dW_k per declared state i, over `lifted.ring` (whose
    generators are the lifted variables, the input atoms and the constant atoms; there are no disturbances)."""

    lifted: LiftedSystem
    wiener: Tuple[str, ...]
    drift: Tuple[object, ...]
    diffusion: Tuple[Tuple[object, ...], ...]


def lift_sde(spec: Spec) -> LiftedSDE:
    return _Lifter(spec).lift_sde()
