"""The laws of a spec: disturbances, initial laws of single states, joint initial laws of groups, `dependent`.

Takes the nodes under `disturbances:`, `initial:` and `dependent:` and a ReadContext (treeringc.frontend.read_nodes);
gives each law as a canonical `Law` (treeringc.laws.distributions) or `JointLaw` (treeringc.laws.gaussian), its
parameters checked at compile time and, where they depend on run-time parameters, again at run time
(`Law.checks`), and the dependent groups as tuples of state names.
"""
from __future__ import annotations

from itertools import combinations
from typing import Dict, Optional, Tuple

import sympy

from ..errors import Location, SpecError, did_you_mean
from ..laws.distributions import FAMILIES, Law, point_law
from ..laws.gaussian import GaussianComponent, JointLaw, is_positive_semidefinite
from .expr import Parameter, decide_sign, is_parametric
from .read_nodes import ReadContext, as_mapping, as_scalar, as_sequence, declared_name, entries
from .yamltree import Mapping, Node, Scalar

JOINT_FAMILIES = ("mvnormal", "mixture")
# Law keys that may be 0 at run time (the law degenerates to a point mass, its closed forms stay finite);
# the compile-time check still asks for a positive number, the other positive keys stay > 0 at run time.
MAY_VANISH_AT_RUN_TIME = {("normal", "std"), ("normal", "var"), ("laplace", "scale"), ("gamma", "scale")}
# |sum of probs - 1| allowed for a discrete law whose probabilities are parameters
PROBABILITY_SUM_TOLERANCE = sympy.Rational(1, 10**12)


def read_law(ctx: ReadContext, node: Node, what: str) -> Law:
    law, shift = _read_law(ctx, node, what, False)
    return law


# The families whose keys may read inputs: each is location + scale x its standard law, so a disturbance
# w ~ F(keys(u)) is w = loc(u) + scale(u) z with z ~ F(standard), and the updates are rewritten in z (a
# run-time coefficient times a disturbance, which every target computes exactly). A negative scale gives the
# same law (the families are symmetric), and a negative var a NaN coefficient (an error when the step runs).
STANDARD_LAWS = {
    "normal": ((("mean", sympy.Integer(0)), ("var", sympy.Integer(1))),
               lambda v: (v["mean"], v["std"] if "std" in v else sympy.sqrt(v["var"]))),
    "laplace": ((("loc", sympy.Integer(0)), ("scale", sympy.Integer(1))), lambda v: (v["loc"], v["scale"])),
    "uniform": ((("low", sympy.Integer(-1)), ("high", sympy.Integer(1))),
                lambda v: ((v["low"] + v["high"]) / 2, (v["high"] - v["low"]) / 2)),
    "point": ((("value", sympy.Integer(0)),), lambda v: (v["value"], sympy.Integer(0))),
}


def read_disturbance(ctx: ReadContext, node: Node, what: str):
    """A disturbance's law, and (location, scale) when its keys read inputs: the law is then the family's
    standard one (STANDARD_LAWS) and the disturbance w stands for location + scale * w in the updates."""
    return _read_law(ctx, node, what, True)


def _reads_inputs(value) -> bool:
    values = value if isinstance(value, tuple) else (value,)
    return any(isinstance(v, sympy.Basic) and any(not isinstance(s, Parameter) for s in v.free_symbols)
               for v in values)


def _read_law(ctx: ReadContext, node: Node, what: str, inputs: bool):
    if isinstance(node, Scalar) and not node.quoted and node.value.strip().lower() in ("", "null", "~"):
        raise SpecError(node.location, f"{what} has no law",
                        "give one, e.g. {dist: normal, mean: 0, std: 1}, or a number for a point mass")
    if isinstance(node, Scalar):
        value = (ctx.input_number if inputs else ctx.number)(node, what)
        if _reads_inputs(value):
            return point_law(sympy.Integer(0), node.location), (value, sympy.Integer(0))
        return point_law(value, node.location), None
    mapping = as_mapping(node, f"the law of {what}")
    found = {key.value: (key, value) for key, value in mapping.items}
    if "dist" not in found:
        raise SpecError(mapping.location, f"the law of {what} needs a 'dist' key",
                        "families: " + ", ".join(FAMILIES))
    family_node = as_scalar(found["dist"][1], "dist")
    family = FAMILIES.get(family_node.value)
    if family is None:
        hint = did_you_mean(family_node.value, FAMILIES) or "families: " + ", ".join(FAMILIES)
        raise SpecError(family_node.location, f"unknown distribution family '{family_node.value}'", hint)
    allowed = ("dist",) + tuple(p.name for p in family.params)
    entries(mapping, allowed, f"a {family.name} law")
    values = {}
    for param in family.params:
        if param.name not in found:
            if param.required:
                raise SpecError(mapping.location, f"{family.name} law of {what} is missing '{param.name}'")
            if param.default is not None:
                values[param.name] = sympy.Integer(param.default)
            continue
        key, value = found[param.name]
        if param.is_list:
            seq = as_sequence(value, f"'{param.name}'")
            values[param.name] = tuple(ctx.number(v, f"an entry of '{param.name}'") for v in seq.items)
        else:
            values[param.name] = (ctx.input_number if inputs else ctx.number)(value, f"parameter '{param.name}'")
            if _reads_inputs(values[param.name]) and family.name not in STANDARD_LAWS:
                raise SpecError(value.location, f"{family.name} parameter '{param.name}' of {what} reads an input",
                                "only the keys of normal, laplace, uniform and point laws may read inputs (they "
                                "are a location and a scale); write the input into the update instead, e.g. "
                                "x + v*w with w ~ " + family.name + " of fixed parameters")
    for group in family.alternatives:
        given = [g for g in group if g in values]
        if len(given) != 1:
            raise SpecError(mapping.location,
                            f"{family.name} law of {what} needs exactly one of " + " or ".join(group))
    if any(_reads_inputs(v) for v in values.values()):
        standard, transform = STANDARD_LAWS[family.name]
        return Law(family.name, standard, mapping.location), transform(values)
    return validate_law(family.name, values, mapping.location, {k: v[1].location for k, v in found.items()},
                        ctx.parameter_defaults, what), None


def read_initial(ctx: ReadContext, entry, state_names):
    """The per-state laws and the joint laws of groups (see `read_joint_law`)."""
    if entry is None:
        return (), ()
    node = as_mapping(entry[1], "initial")
    laws, groups, owner = {}, [], {}
    for key, value in node.items:
        if _is_joint(value):
            if key.value in state_names:
                raise SpecError(key.location, f"a joint law is keyed by a group name, and '{key.value}' is a "
                                "state", f"e.g. pose: {{dist: mvnormal, of: [{key.value}, ...], ...}}")
            group = read_joint_law(ctx, declared_name(key, "initial group"), value, state_names)
            for name, item in zip(group.states, as_sequence(_value_of(value, "of"), "of").items):
                if name in owner:
                    raise SpecError(item.location, f"state '{name}' already has an initial law",
                                    f"given at line {owner[name].line}, column {owner[name].col}")
                owner[name] = item.location
            groups.append(group)
            continue
        if key.value not in state_names:
            hint = did_you_mean(key.value, state_names) or "states: " + ", ".join(state_names)
            raise SpecError(key.location, f"initial law for '{key.value}', which is not a state", hint)
        if key.value in owner:
            raise SpecError(key.location, f"state '{key.value}' already has an initial law",
                            f"given at line {owner[key.value].line}, column {owner[key.value].col}")
        owner[key.value] = key.location
        laws[key.value] = read_law(ctx, value, f"the initial value of '{key.value}'")
    return tuple((name, laws[name]) for name in state_names if name in laws), tuple(groups)


def read_joint_law(ctx: ReadContext, name: str, node: Node, state_names) -> JointLaw:
    """`{dist: mvnormal, of: [x, y], mean: [..], cov: [[..], ..]}` or
    `{dist: mixture, of: [x, y], components: [{weight: .., mean: .., cov: ..}, ..]}`."""
    mapping = as_mapping(node, "a joint law")
    family = _value_of(mapping, "dist").value
    if family == "mvnormal":
        found = entries(mapping, ("dist", "of", "mean", "cov"), "an mvnormal law", ("of", "mean", "cov"))
    else:
        found = entries(mapping, ("dist", "of", "components"), "a mixture law", ("of", "components"))
    of = as_sequence(found["of"][1], "of")
    if not of.items:
        raise SpecError(of.location, f"the joint law '{name}' must name at least one state")
    states = []
    for item in of.items:
        scalar = _state_named(item, state_names, f"the joint law '{name}'")
        if scalar.value in states:
            raise SpecError(scalar.location, f"state '{scalar.value}' is named twice in the joint law '{name}'")
        states.append(scalar.value)
    checks = ()
    if family == "mvnormal":
        component = read_gaussian_component(ctx, found, len(states), None, parametric=True)
        components, checks = (component,), covariance_checks(component.cov, name, found["cov"][1].location)
    else:
        items = as_sequence(found["components"][1], "components")
        if not items.items:
            raise SpecError(items.location, "a mixture needs at least one component")
        components = []
        for item in items.items:
            parts = entries(as_mapping(item, "a mixture component"), ("weight", "mean", "cov"),
                            "a mixture component", ("weight", "mean", "cov"))
            components.append(read_gaussian_component(ctx, parts, len(states), parts["weight"][1]))
        total = sum(c.weight for c in components)
        if abs(float(total) - 1.0) > 1e-12:
            raise SpecError(items.location, f"mixture weights sum to {float(total):g}, not 1")
        components = tuple(GaussianComponent(c.weight / total, c.mean, c.cov) for c in components)
    return JointLaw(name, family, tuple(states), tuple(components), mapping.location, checks)


def read_fixed_number(ctx: ReadContext, node: Node, what: str) -> sympy.Expr:
    """A number of a mixture: no parameters (its weights are checked, and its moments folded, at compile
    time; an mvnormal's entries may be parameters)."""
    value = ctx.number(node, what)
    if is_parametric(value):
        raise SpecError(node.location, f"{what} of a mixture initial law depends on a parameter",
                        "mixtures take numbers (an mvnormal's mean and cov may hold parameters); for a start "
                        "chosen at run time use initial_moments_gaussian(mean, cov)")
    return value


# An mvnormal with parameters in cov is checked at run time through the principal minors that read them (at
# most 2^9 - 1 of them): a parametric covariance over more states is refused at compile time.
MOST_PARAMETRIC_COVARIANCE_STATES = 9
# A principal minor of a covariance may round below 0 when the matrix is singular: det(S_I) >= -tol prod(S_ii)
# (Hadamard: det(S_I) <= prod(S_ii) for a semi-definite S) is the run-time condition.
MINOR_TOLERANCE = sympy.Rational(1, 10**12)


def covariance_checks(cov, name: str, location: Location):
    """The run-time conditions that keep a parametric covariance positive semi-definite: every principal minor
    that reads a parameter is >= 0 (within MINOR_TOLERANCE of the product of its diagonal); the others were
    checked at compile time with the whole matrix."""
    k = len(cov)
    parametric = [(i, j) for i in range(k) for j in range(i, k) if is_parametric(cov[i][j])]
    if not parametric:
        return ()
    if k > MOST_PARAMETRIC_COVARIANCE_STATES:
        raise SpecError(location, f"the covariance of the joint law '{name}' depends on parameters over {k} "
                        f"states, more than the {MOST_PARAMETRIC_COVARIANCE_STATES} whose principal minors are "
                        "checked at run time", "give numbers, or split the law into smaller groups")
    subsets = [s for size in range(1, k + 1) for s in combinations(range(k), size)
               if any(i in s and j in s for i, j in parametric)]
    checks = []
    for subset in subsets:
        block = sympy.Matrix([[cov[i][j] for j in subset] for i in subset])
        minor = sympy.expand(block.det(method="berkowitz")) if len(subset) > 1 else block[0, 0]
        scale = sympy.Mul(*[cov[i][i] for i in subset])
        value = minor + MINOR_TOLERANCE * scale if len(subset) > 1 else minor
        states = ", ".join(str(i + 1) for i in subset)
        checks.append(("cov", value, ">=", f"the covariance of '{name}' must be positive semi-definite (the "
                       f"principal minor of rows {states} is negative)"))
    return tuple(checks)


def read_gaussian_component(ctx: ReadContext, found, k: int, weight_node, parametric: bool = False
                            ) -> GaussianComponent:
    """A normal's weight, mean and cov; with `parametric` (an mvnormal) entries may be parameters, the
    covariance then checked at the parameters' defaults here."""
    def number(node, what):
        return ctx.number(node, what) if parametric else read_fixed_number(ctx, node, what)

    weight = sympy.Integer(1)
    if weight_node is not None:
        weight = read_fixed_number(ctx, weight_node, "a mixture weight")
        if not weight > 0:
            raise SpecError(weight_node.location, f"mixture weights must be positive, not {weight}")
    mean_node = as_sequence(found["mean"][1], "mean")
    if len(mean_node.items) != k:
        raise SpecError(mean_node.location, f"mean has {len(mean_node.items)} entries for {k} states")
    mean = tuple(number(v, "an entry of mean") for v in mean_node.items)
    cov_node = as_sequence(found["cov"][1], "cov")
    rows = []
    for row_node in cov_node.items:
        row = as_sequence(row_node, "a row of cov")
        if len(row.items) != k:
            raise SpecError(row.location, f"a row of cov has {len(row.items)} entries for {k} states",
                            f"cov is the {k} x {k} covariance matrix of the states in `of`, row by row")
        rows.append(tuple(number(v, "an entry of cov") for v in row.items))
    if len(rows) != k:
        raise SpecError(cov_node.location, f"cov has {len(rows)} rows for {k} states",
                        f"cov is the {k} x {k} covariance matrix of the states in `of`, row by row")
    defaults = ctx.parameter_defaults
    symmetric, semidefinite, smallest = is_positive_semidefinite([[v.xreplace(defaults) for v in row]
                                                                  for row in rows])
    if not symmetric or any(rows[i][j] != rows[j][i] for i in range(k) for j in range(i + 1, k)):
        i, j = next((i, j) for i in range(k) for j in range(i + 1, k) if rows[i][j] != rows[j][i])
        raise SpecError(cov_node.items[j].items[i].location,
                        f"cov is not symmetric: entry ({j + 1}, {i + 1}) is {rows[j][i]} but entry "
                        f"({i + 1}, {j + 1}) is {rows[i][j]}")
    if not semidefinite:
        at = " at the parameters' defaults" if any(is_parametric(v) for row in rows for v in row) else ""
        raise SpecError(cov_node.location, f"cov is not positive semi-definite{at} "
                        f"(its smallest eigenvalue is {float(smallest):.6g})",
                        "a covariance matrix has no negative eigenvalues; check the signs and sizes of "
                        "the off-diagonal entries")
    return GaussianComponent(weight, mean, tuple(rows))


def read_dependent(entry, state_names) -> Tuple[Tuple[str, ...], ...]:
    """`dependent: [[x, y], ...]`: groups of states, each state in one group at most."""
    if entry is None:
        return ()
    groups, owner = [], {}
    for group_node in as_sequence(entry[1], "dependent").items:
        group = []
        for item in as_sequence(group_node, "a dependent group").items:
            scalar = _state_named(item, state_names, "dependent")
            if scalar.value in owner:
                raise SpecError(scalar.location, f"state '{scalar.value}' is in two dependent groups")
            owner[scalar.value] = len(groups)
            group.append(scalar.value)
        groups.append(tuple(group))
    return tuple(groups)


def _state_named(node: Node, state_names, place: str) -> Scalar:
    """`node` as the name of one of the states, which it names in `place`."""
    scalar = as_scalar(node, "a state name")
    if scalar.value not in state_names:
        hint = did_you_mean(scalar.value, state_names) or "states: " + ", ".join(state_names)
        raise SpecError(scalar.location, f"'{scalar.value}' in {place} is not a state", hint)
    return scalar


def _value_of(node: Mapping, key: str) -> Optional[Node]:
    return next((value for k, value in node.items if k.value == key), None)


def _is_joint(node: Node) -> bool:
    if not isinstance(node, Mapping):
        return False
    dist = _value_of(node, "dist")
    return isinstance(dist, Scalar) and dist.value in JOINT_FAMILIES


def validate_law(family: str, values: Dict[str, object], location: Location,
                 where: Dict[str, Location], defaults: Optional[Dict[sympy.Symbol, sympy.Expr]] = None,
                 subject: str = "the law") -> Law:
    """Check a law's parameters and return it in canonical form (normal as mean and var).

    A value that depends on run-time parameters is checked at the parameters' defaults here, and the same
    condition becomes a run-time check of the law (`Law.checks`)."""
    defaults = defaults or {}
    checks = []

    def at(name):
        return where.get(name, location)

    def now(value):
        return value.xreplace(defaults) if is_parametric(value) else value

    def require(key, value, relation, text):
        if is_parametric(value):
            checks.append((key, value, relation, text))

    def positive(name):
        value = values[name]
        sign = decide_sign(now(value))
        if sign <= 0:
            shown = now(value) if not is_parametric(value) else f"{now(value)} (the default of '{value}')"
            shown = str(shown).replace("**", "^")
            if not is_parametric(value) and not value.is_Rational:
                shown += " (which is 0 to 1000 digits)" if sign == 0 else f" (= {value.evalf(6)})"
            raise SpecError(at(name), f"{family} parameter '{name}' must be positive, not {shown}")
        relation = ">=" if (family, name) in MAY_VANISH_AT_RUN_TIME else ">"
        require(name, value, relation, f"'{name}' of {subject} ({family}) must be {relation} 0")

    for param in FAMILIES[family].params:
        if param.positive and param.name in values:
            positive(param.name)
    if family == "normal":
        if "std" in values:
            values = {"mean": values["mean"], "var": values["std"] ** 2}
        params = (("mean", values["mean"]), ("var", values["var"]))
    elif family == "uniform":
        if decide_sign(now(values["high"]) - now(values["low"])) <= 0:
            raise SpecError(at("high"), f"uniform law needs low < high (got low={now(values['low'])}, "
                                        f"high={now(values['high'])})")
        require("high", values["high"] - values["low"], ">", f"{subject} (uniform) needs low < high")
        params = (("low", values["low"]), ("high", values["high"]))
    elif family in ("beta", "gamma", "exponential"):
        names = {"beta": ("alpha", "beta"), "gamma": ("shape", "scale"), "exponential": ("rate",)}[family]
        params = tuple((name, values[name]) for name in names)
    elif family == "laplace":
        params = (("loc", values["loc"]), ("scale", values["scale"]))
    elif family == "discrete":
        vals, probs = values["values"], values["probs"]
        if not vals:
            raise SpecError(at("values"), "discrete law needs at least one value")
        if len(vals) != len(probs):
            raise SpecError(at("probs"), f"discrete law has {len(vals)} values but {len(probs)} probabilities")
        if any(decide_sign(now(p)) < 0 for p in probs):
            raise SpecError(at("probs"), "discrete probabilities must not be negative")
        total = sum(probs)
        if abs(float(now(total)) - 1.0) > 1e-12:
            raise SpecError(at("probs"), f"discrete probabilities sum to {float(now(total)):g}, not 1")
        for p in probs:
            require("probs", p, ">=", f"the probabilities of {subject} (discrete) must be >= 0")
        require("probs", PROBABILITY_SUM_TOLERANCE - abs(total - 1), ">=",
                f"the probabilities of {subject} (discrete) must sum to 1")
        params = (("values", tuple(vals)), ("probs", tuple(p / total for p in probs)))
    else:
        params = (("value", values["value"]),)
    return Law(family, params, location, tuple(checks))
