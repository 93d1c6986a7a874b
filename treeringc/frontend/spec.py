"""Stage 1: load and validate a spec into a frozen `Spec`, keeping source positions for later errors."""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from itertools import combinations_with_replacement
from math import comb
from typing import Dict, List, Optional, Tuple

import sympy

from ..laws.distributions import FAMILIES, Law, point_law
from ..errors import Location, SpecError, TreeringcError, did_you_mean
from ..laws.gaussian import GaussianComponent, JointLaw, is_positive_semidefinite
from .expr import (DEFAULT_LIMITS, Limits, Parameter, Scope, decide_sign, is_parametric, parse_condition,
                   parse_expression, parse_number)
from .names import check_identifier, check_spec_name
from ..options import FORMS  # noqa: F401 - re-exported
from .yamltree import MAX_SPEC_BYTES, Mapping, Node, Scalar, Sequence, content_digest, kind_of, parse_yaml

FORMAT_VERSION = 1
TOP_LEVEL_KEYS = ("treeringc", "name", "description", "constants", "parameters", "inputs", "time", "wiener",
                  "states", "disturbances", "initial", "dependent", "moments", "outputs", "constraints", "form",
                  "central")
REQUIRED_KEYS = ("treeringc", "name", "states", "moments")
# keyword arguments of the generated constraint_moments(m, name, params=None, **args) and risk(..., method=...)
CONSTRAINT_KEYWORDS = ("m", "name", "method", "params")
DISCRETISATIONS = ("exact", "euler-maruyama")
TIME_KEYS = ("continuous", "dt", "discretise")


@dataclass(frozen=True)
class Located:
    """A parsed expression and where its text starts."""

    expr: sympy.Expr
    location: Location
    text: str
    scalar: Optional[Scalar] = field(default=None, compare=False, repr=False)

    def at(self, offset: int) -> Location:
        """The file position of character `offset` of the text."""
        return self.scalar.at(offset) if self.scalar is not None else self.location


@dataclass(frozen=True)
class StateDef:
    """A state and its update. In a continuous-time spec `update` is the Euler-Maruyama step
    x + drift*dt + sum_k diffusion_k*W_k (W_k the Wiener increment over dt) and `drift`/`diffusion` are the SDE."""

    name: str
    update: Located
    name_location: Location
    drift: Optional[Located] = None
    diffusion: Tuple[Tuple[str, Located], ...] = ()


@dataclass(frozen=True)
class ContinuousTime:
    """`time: {continuous: true, dt: ..., discretise: ...}` and the spec's Wiener processes."""

    dt: sympy.Expr
    discretise: str                              # "exact" or "euler-maruyama"
    wiener: Tuple[Tuple[str, Location], ...]
    location: Location


@dataclass(frozen=True)
class Outputs:
    mean: Tuple[Located, ...] = ()
    covariance: Tuple[Located, ...] = ()


@dataclass(frozen=True)
class ParameterDef:
    """A run-time parameter: a name, its default value (exact) and an optional description."""

    name: str
    default: sympy.Expr
    description: str
    location: Location

    @property
    def symbol(self) -> Parameter:
        return Parameter(self.name)


@dataclass(frozen=True)
class ConstraintDef:
    """A chance constraint: violated when `violation` > 0 (a polynomial of the states and the `args`)."""

    name: str
    violation: Located          # g, normalised so that the condition reads g > 0
    condition: str              # the spec's text, e.g. "r^2 - (x - ox)^2 - (y - oy)^2 > 0"
    args: Tuple[str, ...]
    description: str
    location: Location


@dataclass(frozen=True)
class SpecSource:
    """Where a spec came from: only the base name and hash ever reach generated files."""

    display_name: str
    sha256: str


@dataclass(frozen=True)
class Spec:
    name: str
    description: str
    constants: Tuple[Tuple[str, sympy.Expr], ...]
    inputs: Tuple[str, ...]
    states: Tuple[StateDef, ...]
    disturbances: Tuple[Tuple[str, Law], ...]
    initial: Tuple[Tuple[str, Law], ...]
    dependent: Tuple[Tuple[str, ...], ...]
    moments: Tuple[Located, ...]
    outputs: Outputs
    form: str
    source: SpecSource
    location: Location
    warnings: Tuple[str, ...] = field(default=())
    constraints: Tuple[ConstraintDef, ...] = field(default=())
    parameters: Tuple[ParameterDef, ...] = field(default=())
    time: Optional[ContinuousTime] = None       # None: a discrete-time spec
    central: bool = False           # propagate means and central moments (treeringc/central.py)

    @property
    def parameter_names(self) -> Tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def defaults(self) -> Dict[sympy.Symbol, sympy.Expr]:
        """Each parameter symbol mapped to its default value (substituting it gives the folded spec)."""
        return {p.symbol: p.default for p in self.parameters}
    # joint initial laws of groups of states (mvnormal, mixture); their states have no entry in `initial`
    initial_groups: Tuple[JointLaw, ...] = field(default=())

    def initial_law_of(self, name: str):
        """The state's own Law, the JointLaw of its group, or None."""
        for group in self.initial_groups:
            if name in group.states:
                return group
        return dict(self.initial).get(name)

    @property
    def state_names(self) -> Tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def notes(self) -> Tuple[str, ...]:
        """What `compile` says after a successful run: states without an initial law can start only from a
        point given at run time."""
        lacking = [state for state in self.states if self.initial_law_of(state.name) is None]
        if not lacking:
            return ()
        names = ", ".join(state.name for state in lacking)
        call = ", ".join(f"{state.name}=..." for state in lacking[:3]) + (", ..." if len(lacking) > 3 else "")
        return (f"{lacking[0].name_location}: note: no initial law for {names}: the generated code starts only "
                f"from points (initial_moments({call})); give laws under `initial:` to start from distributions",)

    @property
    def disturbance_names(self) -> Tuple[str, ...]:
        return tuple(name for name, _ in self.disturbances)

    def symbol(self, name: str) -> sympy.Symbol:
        return sympy.Symbol(name, real=True)


def load_spec(path: str, limits: Limits = DEFAULT_LIMITS, form: Optional[str] = None) -> Spec:
    """Read and validate the spec at `path` ('-' is standard input)."""
    if path == "-":
        data, display = _read_stdin(), "<stdin>"
    else:
        display = path
        try:
            with open(path, "rb") as handle:
                data = handle.read(MAX_SPEC_BYTES + 1)
        except OSError as exc:
            raise SpecError(Location(path, 1, 1), f"cannot read spec: {exc.strerror}") from None
    return load_spec_text(data, display, limits, form)


def _read_stdin() -> bytes:
    """At most the size limit + 1 bytes of standard input (closed or unreadable: a user error)."""
    import sys

    stream = getattr(sys.stdin, "buffer", None)
    try:
        if stream is None:
            raise OSError(0, "it is closed")
        return stream.read(MAX_SPEC_BYTES + 1)
    except (OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else "it is closed"
        raise SpecError(Location("<stdin>", 1, 1), f"cannot read the spec from standard input: {reason}") from None


def load_spec_text(data: bytes, filename: str, limits: Limits = DEFAULT_LIMITS, form: Optional[str] = None) -> Spec:
    try:
        root = parse_yaml(data, filename)
        # The digest covers the content, not comments or layout (see yamltree.content_digest).
        source = SpecSource(os.path.basename(filename), content_digest(root))
        return _SpecReader(root, filename, limits, source, form).read()
    except TreeringcError as exc:
        if len(data) <= MAX_SPEC_BYTES:
            exc.attach_source(filename, data.decode("utf-8", errors="replace"))
        raise


class _SpecReader:
    def __init__(self, root: Node, filename: str, limits: Limits, source: SpecSource, form: Optional[str]):
        self.root, self.filename, self.limits, self.source, self.form_override = root, filename, limits, source, form
        self.warnings: List[str] = []

    # --- node helpers ----------------------------------------------------------------------------
    def mapping(self, node: Node, what: str) -> Mapping:
        if not isinstance(node, Mapping):
            raise SpecError(node.location, f"{what} must be a mapping, not {kind_of(node)}")
        return node

    def sequence(self, node: Node, what: str) -> Sequence:
        if not isinstance(node, Sequence):
            raise SpecError(node.location, f"{what} must be a list, not {kind_of(node)}")
        return node

    def scalar(self, node: Node, what: str) -> Scalar:
        if not isinstance(node, Scalar):
            raise SpecError(node.location, f"{what} must be a single value, not {kind_of(node)}")
        return node

    def keys(self, node: Mapping, allowed, what: str, required=()) -> Dict[str, Tuple[Scalar, Node]]:
        found = {}
        for key, value in node.items:
            if key.value not in allowed:
                hint = did_you_mean(key.value, allowed) or "allowed keys: " + ", ".join(allowed)
                raise SpecError(key.location, f"unknown key '{key.value}' in {what}", hint)
            found[key.value] = (key, value)
        for name in required:
            if name not in found:
                raise SpecError(node.location, f"{what} is missing the required key '{name}'")
        return found

    def declared_name(self, key: Scalar, what: str) -> str:
        if what == "state" and key.value.endswith("'") and key.value[:-1].isidentifier():
            raise SpecError(key.location, f"state name '{key.value}' has a prime",
                            f"drop the prime: `{key.value[:-1]}: ...` gives the state's next value")
        if key.looks_boolean_or_null:
            raise SpecError(key.location, f"'{key.value}' as {what} name is read by YAML as a boolean or null",
                            f"quote it: \"{key.value}\"")
        check_identifier(key.value, key.location, what)
        return key.value

    # --- the spec ----------------------------------------------------------------------------------
    def read(self) -> Spec:
        top = self.mapping(self.root, "a spec")
        found = self.keys(top, TOP_LEVEL_KEYS, "the spec", REQUIRED_KEYS)
        self.version(found["treeringc"][1])
        name_node = self.scalar(found["name"][1], "name")
        check_spec_name(name_node.value, name_node.location)
        description = ""
        if "description" in found:
            description = self.scalar(found["description"][1], "description").value

        self.names: Dict[str, Tuple[str, Location]] = {}
        constants = self.constants(found.get("constants"))
        parameters = self.parameters(found.get("parameters"), dict(constants))
        inputs = self.name_list(found.get("inputs"), "input")
        states_node = self.mapping(found["states"][1], "states")
        if not states_node.items:
            raise SpecError(states_node.location, "states must declare at least one state")
        state_keys = [(self.declared_name(k, "state"), k) for k, _ in states_node.items]
        for name, key in state_keys:
            self.declare(name, "state", key.location)
        self.constant_env = {name: value for name, value in constants}
        self.constant_env.update({p.name: p.symbol for p in parameters})
        self.parameter_defaults = {p.symbol: p.default for p in parameters}
        time = self.time(found.get("time"), found.get("wiener"))
        disturbance_items = []
        if "disturbances" in found and time is not None:
            raise SpecError(found["disturbances"][0].location, "a continuous-time spec has no disturbances",
                            "noise enters through the Wiener processes: list them under `wiener:` and give each "
                            "state a diffusion, e.g. theta: {drift: u_w, diffusion: {W_theta: 0.1}}")
        if "disturbances" in found:
            dnode = self.mapping(found["disturbances"][1], "disturbances")
            for key, value in dnode.items:
                name = self.declared_name(key, "disturbance")
                self.declare(name, "disturbance", key.location)
                disturbance_items.append((name, key, value))

        env = dict(self.constant_env)
        for name in [n for n, _ in state_keys] + list(inputs) + [n for n, _, _ in disturbance_items]:
            env[name] = sympy.Symbol(name, real=True)
        self.env = env

        # Once every name is declared, the sections below are independent of each other: each error is
        # found precisely, so they are collected and reported together (sorted by position).
        errors: List[SpecError] = []
        attempt = _Attempts(errors)
        if time is None:
            states = tuple(
                StateDef(name, attempt(self.discrete_update, value, name), key.location)
                for (name, key), (_, value) in zip(state_keys, states_node.items)
            )
            disturbances = tuple((name, attempt(self.law, value, f"disturbance '{name}'"))
                                 for name, _, value in disturbance_items)
        else:
            states = tuple(attempt(self.sde_state, name, key, value, time)
                           for (name, key), (_, value) in zip(state_keys, states_node.items))
            disturbances = tuple((name, Law("normal", (("mean", sympy.Integer(0)), ("var", time.dt)), location))
                                 for name, location in time.wiener)
        initial, initial_groups = attempt(self.initial, found.get("initial"), [n for n, _ in state_keys]) \
            or ((), ())
        dependent = attempt(self.dependent, found.get("dependent"), [n for n, _ in state_keys])
        state_env = {n: env[n] for n, _ in state_keys}
        moments = attempt(self.moments, found["moments"][1], state_env)
        outputs = attempt(self.outputs, found.get("outputs"), state_env)
        constraints = attempt(self.constraints, found.get("constraints"), state_env)
        form = self.form_override or attempt(self.form, found.get("form"))
        central = attempt(self.central, found.get("central"))
        attempt.raise_collected()
        self.check_used(states, inputs, disturbances, "Wiener process" if time is not None else "disturbance")
        return Spec(name_node.value, description, constants, inputs, states, disturbances, initial, dependent,
                    moments, outputs, form, self.source, top.location, tuple(self.warnings), constraints,
                    parameters, time, initial_groups=initial_groups,
                    central=bool(central))

    # --- continuous time ---------------------------------------------------------------------------
    def time(self, entry, wiener_entry) -> Optional[ContinuousTime]:
        if entry is None:
            if wiener_entry is not None:
                raise SpecError(wiener_entry[0].location, "Wiener processes need a continuous-time spec",
                                "add time: {continuous: true, dt: 0.1, discretise: exact}")
            return None
        node = self.mapping(entry[1], "time")
        found = self.keys(node, TIME_KEYS, "time", TIME_KEYS)
        flag = self.scalar(found["continuous"][1], "time.continuous")
        if flag.quoted or flag.value.lower() not in ("true", "false"):
            raise SpecError(flag.location, f"time.continuous must be true or false, not '{flag.value}'")
        if flag.value.lower() == "false":
            raise SpecError(flag.location, "only continuous time is configured under `time`",
                            "a discrete-time spec has no time section: remove it")
        dt_node = self.scalar(found["dt"][1], "time.dt")
        dt = self.number(dt_node, "time.dt")
        if is_parametric(dt):
            raise SpecError(dt_node.location, "time.dt must be fixed at compile time, not a run-time parameter",
                            "give a number or an expression of constants")
        if not dt > 0:
            raise SpecError(dt_node.location, f"time.dt must be positive, not {dt}")
        method = self.scalar(found["discretise"][1], "time.discretise")
        if method.value not in DISCRETISATIONS:
            hint = did_you_mean(method.value, DISCRETISATIONS) or "discretisations: " + ", ".join(DISCRETISATIONS)
            raise SpecError(method.location, f"unknown discretisation '{method.value}'", hint)
        wiener = []
        if wiener_entry is not None:
            for item in self.sequence(wiener_entry[1], "wiener").items:
                scalar = self.scalar(item, "a Wiener process name")
                name = self.declared_name(scalar, "Wiener process")
                self.declare(name, "Wiener process", scalar.location)
                wiener.append((name, scalar.location))
        return ContinuousTime(dt, method.value, tuple(wiener), node.location)

    def sde_state(self, name: str, key: Scalar, node: Node, time: ContinuousTime) -> StateDef:
        """{drift: f, diffusion: {W: g, ...}}, kept as the SDE and as its Euler-Maruyama step."""
        if not isinstance(node, Mapping):
            raise SpecError(node.location, f"state '{name}' of a continuous-time spec must be a mapping, not "
                            f"{kind_of(node)}", f"write {name}: {{drift: EXPR, diffusion: {{W: EXPR}}}}")
        found = self.keys(node, ("drift", "diffusion"), f"state '{name}'")
        scope = self.scope("states, inputs, constants and parameters", ("state", "input", "constant", "parameter"))
        drift = diffusion_node = None
        if "drift" in found:
            scalar = self.scalar(found["drift"][1], f"the drift of '{name}'")
            drift = Located(parse_expression(scalar, self.env, self.limits, f"the drift of '{name}'", scope),
                            scalar.location, scalar.value)
        diffusion = []
        if "diffusion" in found:
            diffusion_node = self.mapping(found["diffusion"][1], f"the diffusion of '{name}'")
            wiener = [w for w, _ in time.wiener]
            for w_key, value in diffusion_node.items:
                if w_key.value not in wiener:
                    hint = did_you_mean(w_key.value, wiener) or (
                        "Wiener processes: " + ", ".join(wiener) if wiener else "declare it under `wiener:`")
                    raise SpecError(w_key.location, f"'{w_key.value}' in the diffusion of '{name}' is not a "
                                    "Wiener process", hint)
                what = f"the diffusion of '{name}' on {w_key.value}"
                scalar = self.scalar(value, what)
                diffusion.append((w_key.value, Located(parse_expression(scalar, self.env, self.limits, what, scope),
                                                       scalar.location, scalar.value)))
        step = self.env[name] + (drift.expr * time.dt if drift is not None else 0)
        for w, located in diffusion:
            step += located.expr * sympy.Symbol(w, real=True)
        where = diffusion[0][1] if diffusion else drift if drift is not None else None
        location = where.location if where is not None else node.location
        text = where.text if where is not None else name
        return StateDef(name, Located(step, location, text), key.location, drift, tuple(diffusion))


    def version(self, node: Node) -> None:
        scalar = self.scalar(node, "treeringc (the format version)")
        if scalar.value.strip() != str(FORMAT_VERSION):
            raise SpecError(scalar.location, f"unsupported spec format version '{scalar.value}'",
                            f"this treeringc reads format version {FORMAT_VERSION}")

    def declare(self, name: str, kind: str, location: Location) -> None:
        if name in self.names:
            other_kind, other = self.names[name]
            raise SpecError(location, f"'{name}' is already declared as {other_kind}",
                            f"first declared at line {other.line}, column {other.col}")
        if name == "pi":
            raise SpecError(location, "'pi' is predefined and cannot be declared")
        # Backends may derive upper-case macro names, and files may land on case-insensitive file systems.
        folded = getattr(self, "_folded", None)
        if folded is None:
            folded = self._folded = {}
        other_name = folded.get(name.lower())
        if other_name is not None:
            other_kind, other = self.names[other_name]
            raise SpecError(location, f"{kind} '{name}' differs from {other_kind} '{other_name}' only in case",
                            f"'{other_name}' is at line {other.line}, column {other.col}; names must differ "
                            f"ignoring case")
        folded[name.lower()] = name
        self.names[name] = (kind, location)

    def scope(self, label: str, allowed_kinds) -> Scope:
        """Explains names declared in the spec but not usable where they appear (built once per kind of
        field, after every name is declared)."""
        cache = self.__dict__.setdefault("_scopes", {})
        key = (label, tuple(allowed_kinds))
        if key not in cache:
            article = {"state": "a state", "input": "an input", "disturbance": "a disturbance",
                       "constant": "a constant", "Wiener process": "a Wiener process"}
            article["parameter"] = "a parameter"
            cache[key] = Scope(label, {name: article[kind] for name, (kind, _) in self.names.items()
                                       if kind not in allowed_kinds})
        return cache[key]

    def constants(self, entry) -> Tuple[Tuple[str, sympy.Expr], ...]:
        if entry is None:
            return ()
        node = self.mapping(entry[1], "constants")
        values: Dict[str, sympy.Expr] = {}
        for key, value in node.items:
            name = self.declared_name(key, "constant")
            self.declare(name, "constant", key.location)
            values[name] = parse_number(self.scalar(value, f"constant '{name}'"), values, self.limits,
                                        f"constant '{name}'")
        return tuple(values.items())

    def parameters(self, entry, numbers) -> Tuple[ParameterDef, ...]:
        """`parameters:`, a mapping of names to a default (a number) or {default: ..., description: ...}."""
        if entry is None:
            return ()
        node = self.mapping(entry[1], "parameters")
        result = []
        for key, value in node.items:
            name = self.declared_name(key, "parameter")
            what = f"the default of parameter '{name}'"
            description = ""
            if isinstance(value, Mapping):
                found = self.keys(value, ("default", "description"), f"parameter '{name}'", ("default",))
                if "description" in found:
                    description = self.scalar(found["description"][1], "description").value
                value = found["default"][1]
            default = parse_number(self.scalar(value, what), numbers, self.limits, what,
                                   Scope("numbers, pi and the declared constants"))
            self.declare(name, "parameter", key.location)
            result.append(ParameterDef(name, default, description, key.location))
        return tuple(result)

    def name_list(self, entry, kind: str) -> Tuple[str, ...]:
        if entry is None:
            return ()
        node = self.sequence(entry[1], kind + "s")
        names = []
        for item in node.items:
            scalar = self.scalar(item, f"an {kind} name")
            name = self.declared_name(scalar, kind)
            self.declare(name, kind, scalar.location)
            names.append(name)
        return tuple(names)

    def expression(self, node: Node, what: str) -> Located:
        scalar = self.scalar(node, what)
        return Located(parse_expression(scalar, self.env, self.limits, what), scalar.location, scalar.value, scalar)

    def discrete_update(self, node: Node, name: str) -> Located:
        if isinstance(node, Mapping) and any(k.value in ("drift", "diffusion") for k, _ in node.items):
            raise SpecError(node.location, f"state '{name}' has a drift/diffusion, which needs a continuous-time "
                            "spec", "add time: {continuous: true, dt: 0.1, discretise: exact} (or "
                            "euler-maruyama), or write the update x_{t+1} as one expression")
        return self.expression(node, f"update of state '{name}'")

    def number(self, node: Node, what: str) -> sympy.Expr:
        return parse_number(self.scalar(node, what), self.constant_env, self.limits, what,
                            self.scope("numbers, pi, the declared constants and parameters",
                                       ("constant", "parameter")))

    def law(self, node: Node, what: str) -> Law:
        if isinstance(node, Scalar) and not node.quoted and node.value.strip().lower() in ("", "null", "~"):
            raise SpecError(node.location, f"{what} has no law",
                            "give one, e.g. {dist: normal, mean: 0, std: 1}, or a number for a point mass")
        if isinstance(node, Scalar):
            return point_law(self.number(node, what), node.location)
        mapping = self.mapping(node, f"the law of {what}")
        found = {key.value: (key, value) for key, value in mapping.items}
        if "dist" not in found:
            raise SpecError(mapping.location, f"the law of {what} needs a 'dist' key",
                            "families: " + ", ".join(FAMILIES))
        family_node = self.scalar(found["dist"][1], "dist")
        family = FAMILIES.get(family_node.value)
        if family is None:
            hint = did_you_mean(family_node.value, FAMILIES) or "families: " + ", ".join(FAMILIES)
            raise SpecError(family_node.location, f"unknown distribution family '{family_node.value}'", hint)
        allowed = ("dist",) + tuple(p.name for p in family.params)
        self.keys(mapping, allowed, f"a {family.name} law")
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
                seq = self.sequence(value, f"'{param.name}'")
                values[param.name] = tuple(self.number(v, f"an entry of '{param.name}'") for v in seq.items)
            else:
                values[param.name] = self.number(value, f"parameter '{param.name}'")
        for group in family.alternatives:
            given = [g for g in group if g in values]
            if len(given) != 1:
                raise SpecError(mapping.location,
                                f"{family.name} law of {what} needs exactly one of " + " or ".join(group))
        return validate_law(family.name, values, mapping.location, {k: v[1].location for k, v in found.items()},
                            self.parameter_defaults, what)

    def initial(self, entry, state_names):
        """The per-state laws and the joint laws of groups (see `joint_law`)."""
        if entry is None:
            return (), ()
        node = self.mapping(entry[1], "initial")
        laws, groups, owner = {}, [], {}
        for key, value in node.items:
            if _is_joint(value):
                if key.value in state_names:
                    raise SpecError(key.location, f"a joint law is keyed by a group name, and '{key.value}' is a "
                                    "state", f"e.g. pose: {{dist: mvnormal, of: [{key.value}, ...], ...}}")
                group = self.joint_law(self.declared_name(key, "initial group"), value, state_names)
                for name, item in zip(group.states, self.sequence(_value_of(value, "of"), "of").items):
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
            laws[key.value] = self.law(value, f"the initial value of '{key.value}'")
        return tuple((name, laws[name]) for name in state_names if name in laws), tuple(groups)

    def joint_law(self, name: str, node: Node, state_names) -> JointLaw:
        """`{dist: mvnormal, of: [x, y], mean: [..], cov: [[..], ..]}` or
        `{dist: mixture, of: [x, y], components: [{weight: .., mean: .., cov: ..}, ..]}`."""
        mapping = self.mapping(node, "a joint law")
        family = _value_of(mapping, "dist").value
        if family == "mvnormal":
            found = self.keys(mapping, ("dist", "of", "mean", "cov"), "an mvnormal law", ("of", "mean", "cov"))
        else:
            found = self.keys(mapping, ("dist", "of", "components"), "a mixture law", ("of", "components"))
        of = self.sequence(found["of"][1], "of")
        if not of.items:
            raise SpecError(of.location, f"the joint law '{name}' must name at least one state")
        states = []
        for item in of.items:
            scalar = self.scalar(item, "a state name")
            if scalar.value not in state_names:
                hint = did_you_mean(scalar.value, state_names) or "states: " + ", ".join(state_names)
                raise SpecError(scalar.location, f"'{scalar.value}' in the joint law '{name}' is not a state", hint)
            if scalar.value in states:
                raise SpecError(scalar.location, f"state '{scalar.value}' is named twice in the joint law '{name}'")
            states.append(scalar.value)
        if family == "mvnormal":
            components = (self.gaussian_component(found, len(states), None),)
        else:
            items = self.sequence(found["components"][1], "components")
            if not items.items:
                raise SpecError(items.location, "a mixture needs at least one component")
            components = []
            for item in items.items:
                parts = self.keys(self.mapping(item, "a mixture component"), ("weight", "mean", "cov"),
                                  "a mixture component", ("weight", "mean", "cov"))
                components.append(self.gaussian_component(parts, len(states), parts["weight"][1]))
            total = sum(c.weight for c in components)
            if abs(float(total) - 1.0) > 1e-12:
                raise SpecError(items.location, f"mixture weights sum to {float(total):g}, not 1")
            components = tuple(GaussianComponent(c.weight / total, c.mean, c.cov) for c in components)
        return JointLaw(name, family, tuple(states), tuple(components), mapping.location)

    def fixed_number(self, node: Node, what: str) -> sympy.Expr:
        """A number of a joint law: no parameters (the covariance is checked, and its moments folded, at
        compile time)."""
        value = self.number(node, what)
        if is_parametric(value):
            raise SpecError(node.location, f"{what} of a joint initial law depends on a parameter",
                            "joint laws (mvnormal, mixture) take numbers; for a start chosen at run time use "
                            "initial_moments_gaussian(mean, cov)")
        return value

    def gaussian_component(self, found, k: int, weight_node) -> GaussianComponent:
        weight = sympy.Integer(1)
        if weight_node is not None:
            weight = self.fixed_number(weight_node, "a mixture weight")
            if not weight > 0:
                raise SpecError(weight_node.location, f"mixture weights must be positive, not {weight}")
        mean_node = self.sequence(found["mean"][1], "mean")
        if len(mean_node.items) != k:
            raise SpecError(mean_node.location, f"mean has {len(mean_node.items)} entries for {k} states")
        mean = tuple(self.fixed_number(v, "an entry of mean") for v in mean_node.items)
        cov_node = self.sequence(found["cov"][1], "cov")
        rows = []
        for row_node in cov_node.items:
            row = self.sequence(row_node, "a row of cov")
            if len(row.items) != k:
                raise SpecError(row.location, f"a row of cov has {len(row.items)} entries for {k} states",
                                f"cov is the {k} x {k} covariance matrix of the states in `of`, row by row")
            rows.append(tuple(self.fixed_number(v, "an entry of cov") for v in row.items))
        if len(rows) != k:
            raise SpecError(cov_node.location, f"cov has {len(rows)} rows for {k} states",
                            f"cov is the {k} x {k} covariance matrix of the states in `of`, row by row")
        symmetric, semidefinite, smallest = is_positive_semidefinite(rows)
        if not symmetric:
            i, j = next((i, j) for i in range(k) for j in range(i + 1, k) if rows[i][j] != rows[j][i])
            raise SpecError(cov_node.items[j].items[i].location,
                            f"cov is not symmetric: entry ({j + 1}, {i + 1}) is {rows[j][i]} but entry "
                            f"({i + 1}, {j + 1}) is {rows[i][j]}")
        if not semidefinite:
            raise SpecError(cov_node.location, "cov is not positive semi-definite "
                            f"(its smallest eigenvalue is {float(smallest):.6g})",
                            "a covariance matrix has no negative eigenvalues; check the signs and sizes of "
                            "the off-diagonal entries")
        return GaussianComponent(weight, mean, tuple(rows))

    def dependent(self, entry, state_names) -> Tuple[Tuple[str, ...], ...]:
        if entry is None:
            return ()
        groups, owner = [], {}
        for group_node in self.sequence(entry[1], "dependent").items:
            group = []
            for item in self.sequence(group_node, "a dependent group").items:
                scalar = self.scalar(item, "a state name")
                if scalar.value not in state_names:
                    hint = did_you_mean(scalar.value, state_names) or "states: " + ", ".join(state_names)
                    raise SpecError(scalar.location, f"'{scalar.value}' in dependent is not a state", hint)
                if scalar.value in owner:
                    raise SpecError(scalar.location, f"state '{scalar.value}' is in two dependent groups")
                owner[scalar.value] = len(groups)
                group.append(scalar.value)
            groups.append(tuple(group))
        return tuple(groups)

    def monomial(self, node: Node, env, what: str) -> Located:
        scalar = self.scalar(node, what)
        text = scalar.value.strip()
        if text.startswith("E[") and text.endswith("]"):
            raise SpecError(scalar.location, f"write the moment {text} as {text[2:-1].strip()}",
                            "moments list products of states; E[...] is implied")
        return Located(parse_expression(scalar, env, self.limits, what, self.scope("states", ("state",))),
                       scalar.location, scalar.value)

    def moments(self, node: Node, env) -> Tuple[Located, ...]:
        seq = self.sequence(node, "moments")
        if not seq.items:
            raise SpecError(seq.location, "moments must list at least one moment")
        items: List[Located] = []
        for item in seq.items:
            if isinstance(item, Mapping):
                found = self.keys(item, ("order", "of"), "a moment group", ("order", "of"))
                order_node = self.scalar(found["order"][1], "order")
                order = parse_number(order_node, {}, self.limits, "order")
                if not order.is_Integer or not 1 <= order <= self.limits.max_exponent:
                    raise SpecError(order_node.location,
                                    f"order must be an integer from 1 to {self.limits.max_exponent}")
                of = self.sequence(found["of"][1], "of")
                if not of.items:
                    raise SpecError(of.location, "a moment group must list at least one variable in 'of'",
                                    "e.g. {order: 2, of: [x, y]}")
                variables = [self.monomial(v, env, "a moment variable") for v in of.items]
                count = comb(len(variables) + int(order), int(order)) - 1
                if len(items) + count > self.limits.max_requested_moments:
                    raise SpecError(item.location, f"moment group asks for {count} moments, more than the limit of "
                                                   f"{self.limits.max_requested_moments} requested moments")
                for degree in range(1, int(order) + 1):
                    for combo in combinations_with_replacement(variables, degree):
                        product = sympy.Mul(*[v.expr for v in combo])
                        items.append(Located(product, combo[0].location, "*".join(v.text for v in combo)))
            else:
                items.append(self.monomial(item, env, "a moment"))
        return tuple(items)

    def outputs(self, entry, env) -> Outputs:
        if entry is None:
            return Outputs()
        node = self.mapping(entry[1], "outputs")
        found = self.keys(node, ("mean", "covariance"), "outputs")
        lists = {}
        for key in ("mean", "covariance"):
            if key in found:
                lists[key] = tuple(self.monomial(v, env, f"an outputs.{key} variable")
                                   for v in self.sequence(found[key][1], f"outputs.{key}").items)
        return Outputs(lists.get("mean", ()), lists.get("covariance", ()))

    def constraints(self, entry, state_env) -> Tuple[ConstraintDef, ...]:
        if entry is None:
            return ()
        node = self.mapping(entry[1], "constraints")
        result = []
        seen: Dict[str, Location] = {}
        for key, value in node.items:
            name = self.declared_name(key, "constraint")
            if name in seen:
                raise SpecError(key.location, f"constraint '{name}' is declared twice")
            seen[name] = key.location
            what = f"constraint '{name}'"
            found = self.keys(self.mapping(value, what), ("violated_if", "args", "description"), what,
                              ("violated_if",))
            args: List[str] = []
            env = {**self.constant_env, **state_env}
            if "args" in found:
                for item in self.sequence(found["args"][1], f"the args of {what}").items:
                    scalar = self.scalar(item, "an argument name")
                    arg = self.declared_name(scalar, "constraint argument")
                    if arg in self.names or arg in args:
                        raise SpecError(scalar.location, f"argument '{arg}' of {what} is already declared",
                                        "arguments need names of their own")
                    if arg in CONSTRAINT_KEYWORDS:
                        raise SpecError(scalar.location, f"argument name '{arg}' is a keyword of the generated "
                                        f"constraint functions", "choose another name")
                    args.append(arg)
                    env[arg] = sympy.Symbol(arg, real=True)
            description = ""
            if "description" in found:
                description = self.scalar(found["description"][1], "description").value
            scalar = self.scalar(found["violated_if"][1], f"violated_if of {what}")
            scope = self.scope("states, constants and the constraint's args", ("state", "constant"))
            left, operator, right = parse_condition(scalar, env, self.limits, f"violated_if of {what}", scope)
            violation = left - right if operator == ">" else right - left
            result.append(ConstraintDef(name, Located(violation, scalar.location, scalar.value), scalar.value,
                                        tuple(args), description, key.location))
        return tuple(result)

    def form(self, entry) -> str:
        if entry is None:
            return "reduced"
        scalar = self.scalar(entry[1], "form")
        if scalar.value not in FORMS:
            raise SpecError(scalar.location, f"unknown form '{scalar.value}'", "forms: reduced, unreduced")
        return scalar.value

    def central(self, entry) -> bool:
        if entry is None:
            return False
        scalar = self.scalar(entry[1], "central")
        value = scalar.value.strip().lower()
        if scalar.quoted or value not in ("true", "false"):
            raise SpecError(scalar.location, f"central must be true or false, not '{scalar.value}'",
                            "central: true propagates means and central moments (exact far from the origin)")
        return value == "true"

    def check_used(self, states, inputs, disturbances, noise_kind: str = "disturbance") -> None:
        used = set()
        for state in states:
            used |= {s.name for s in state.update.expr.free_symbols}
        for name in inputs:
            if name not in used:
                kind, location = self.names[name]
                self.warnings.append(f"{location}: warning: input '{name}' is never used")
        for name, law in disturbances:
            if name not in used:
                kind, location = self.names[name]
                self.warnings.append(f"{location}: warning: {noise_kind} '{name}' is never used")


JOINT_FAMILIES = ("mvnormal", "mixture")


def _value_of(node: Mapping, key: str) -> Optional[Node]:
    return next((value for k, value in node.items if k.value == key), None)


def _is_joint(node: Node) -> bool:
    if not isinstance(node, Mapping):
        return False
    dist = _value_of(node, "dist")
    return isinstance(dist, Scalar) and dist.value in JOINT_FAMILIES


class _Attempts:
    """Run independent checks, keeping their SpecErrors (at most MAX_REPORTED) to raise together."""

    MAX_REPORTED = 20

    def __init__(self, errors: List[SpecError]):
        self.errors = errors

    def __call__(self, function, *args):
        try:
            return function(*args)
        except SpecError as exc:
            self.errors.append(exc)
            return None

    def raise_collected(self) -> None:
        if len(self.errors) == 1:
            raise self.errors[0]
        if self.errors:
            ordered = sorted(self.errors, key=lambda e: (e.location.line, e.location.col))
            raise TreeringcError([d for e in ordered[:self.MAX_REPORTED] for d in e.diagnostics])


# Law keys that may be 0 at run time (the law degenerates to a point mass, its closed forms stay finite);
# the compile-time check still asks for a positive number, the other positive keys stay > 0 at run time.
MAY_VANISH_AT_RUN_TIME = {("normal", "std"), ("normal", "var"), ("laplace", "scale"), ("gamma", "scale")}
# |sum of probs - 1| allowed for a discrete law whose probabilities are parameters
PROBABILITY_SUM_TOLERANCE = sympy.Rational(1, 10**12)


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



def substitute_parameters(spec: Spec, values: Dict[str, float]) -> Spec:
    """`spec` with each parameter replaced by its value in `values` (or its default) as an exact number: the
    folded spec, which a simulation of the original system reads."""
    if not spec.parameters:
        return spec
    from dataclasses import replace

    mapping = {p.symbol: sympy.Rational(values[p.name]) if p.name in values else p.default for p in spec.parameters}

    def law_at(law: Law) -> Law:
        params = tuple((key, tuple(v.xreplace(mapping) for v in value) if isinstance(value, tuple)
                        else sympy.sympify(value).xreplace(mapping)) for key, value in law.params)
        return Law(law.family, params, law.location)

    states = tuple(replace(s, update=replace(s.update, expr=s.update.expr.xreplace(mapping))) for s in spec.states)
    constraints = tuple(replace(c, violation=replace(c.violation, expr=c.violation.expr.xreplace(mapping)))
                        for c in spec.constraints)
    return replace(spec, states=states, parameters=(), constraints=constraints,
                   disturbances=tuple((name, law_at(law)) for name, law in spec.disturbances),
                   initial=tuple((name, law_at(law)) for name, law in spec.initial))
