"""The top level of a spec: its header, the declarations, and the order in which the sections are read.

Takes the YAML tree of a spec (treeringc.frontend.yamltree), the limits, the spec's `SpecSource` and an optional
form that overrides the spec's own; gives the frozen `Spec` (treeringc.frontend.spec_types), or raises the
SpecErrors found. The header and every declaration (constants, parameters, inputs, states, time and Wiener
processes, disturbances) are read first, stopping at the first error; the sections after them (read_dynamics,
read_laws, read_requests, form, central, closure) are independent, so their errors are collected and reported together,
sorted by position.
"""
from __future__ import annotations

from dataclasses import replace
from typing import List, Optional, Tuple

import sympy

from ..errors import SpecError, TreeringcError
from ..laws.distributions import Law
from ..options import FORMS
from .expr import Limits, Scope, parse_number
from .names import check_spec_name
from .read_closure import read_closure
from .read_dynamics import read_discrete_update, read_sde_state, read_time
from .read_laws import read_dependent, read_disturbance, read_initial, read_law
from .read_nodes import (Declarations, ReadContext, as_mapping, as_scalar, as_sequence, declared_name,
                         description_of, entries)
from .read_requests import read_constraints, read_moments, read_outputs
from .spec_types import FORMAT_VERSION, REQUIRED_KEYS, TOP_LEVEL_KEYS, ParameterDef, Spec, SpecSource, StateDef
from .yamltree import Mapping, Node


def read_spec(root: Node, limits: Limits, source: SpecSource, form_override: Optional[str] = None) -> Spec:
    top = as_mapping(root, "a spec")
    found = entries(top, TOP_LEVEL_KEYS, "the spec", REQUIRED_KEYS)
    _read_version(found["treeringc"][1])
    name_node = as_scalar(found["name"][1], "name")
    check_spec_name(name_node.value, name_node.location)
    description = description_of(found)

    declarations = Declarations()
    constants = _read_constants(declarations, found.get("constants"), limits)
    parameters = _read_parameters(declarations, found.get("parameters"), dict(constants), limits)
    inputs = _read_names(declarations, found.get("inputs"), "input")
    states_node = as_mapping(found["states"][1], "states")
    if not states_node.items:
        raise SpecError(states_node.location, "states must declare at least one state")
    state_keys = [(declared_name(k, "state"), k) for k, _ in states_node.items]
    for name, key in state_keys:
        declarations.declare(name, "state", key.location)
    constant_env = {name: value for name, value in constants}
    constant_env.update({p.name: p.symbol for p in parameters})
    ctx = ReadContext(limits, declarations, constant_env, {p.symbol: p.default for p in parameters})
    time = read_time(ctx, found.get("time"), found.get("wiener"))
    disturbance_items = []
    if "disturbances" in found and time is not None:
        raise SpecError(found["disturbances"][0].location, "a continuous-time spec has no disturbances",
                        "noise enters through the Wiener processes: list them under `wiener:` and give each "
                        "state a diffusion, e.g. theta: {drift: u_w, diffusion: {W_theta: 0.1}}")
    if "disturbances" in found:
        dnode = as_mapping(found["disturbances"][1], "disturbances")
        for key, value in dnode.items:
            name = declared_name(key, "disturbance")
            declarations.declare(name, "disturbance", key.location)
            disturbance_items.append((name, key, value))

    env = dict(constant_env)
    for name in [n for n, _ in state_keys] + list(inputs) + [n for n, _, _ in disturbance_items]:
        env[name] = sympy.Symbol(name, real=True)
    # an approximate closure (read first: the updates may then hold smooth functions of states)
    closure = _closure_or_error(found.get("closure"))
    ctx = replace(ctx, env=env, expands=closure[0] is not None and time is None)

    # Once every name is declared, the sections below are independent of each other: each error is
    # found precisely, so they are collected and reported together (sorted by position).
    attempt = _Attempts()
    if time is None:
        states = tuple(
            StateDef(name, attempt(read_discrete_update, ctx, value, name), key.location)
            for (name, key), (_, value) in zip(state_keys, states_node.items)
        )
        read = [(name, attempt(read_disturbance, ctx, value, f"disturbance '{name}'") or (None, None))
                for name, _, value in disturbance_items]
        disturbances = tuple((name, law) for name, (law, _) in read)
        written = states    # a point law's w leaves the updates; its input enters them: both are used
        states = _standardised(states, {env[name]: shift for name, (_, shift) in read if shift is not None})
    else:
        states = tuple(attempt(read_sde_state, ctx, name, key, value, time)
                       for (name, key), (_, value) in zip(state_keys, states_node.items))
        disturbances = tuple((name, Law("normal", (("mean", sympy.Integer(0)), ("var", time.dt)), location))
                             for name, location in time.wiener)
    state_names = [n for n, _ in state_keys]
    initial, initial_groups = attempt(read_initial, ctx, found.get("initial"), state_names) or ((), ())
    dependent = attempt(read_dependent, found.get("dependent"), state_names)
    state_env = {n: env[n] for n in state_names}
    moments = attempt(read_moments, ctx, found["moments"][1], state_env)
    outputs = attempt(read_outputs, ctx, found.get("outputs"), state_env)
    constraints = attempt(read_constraints, ctx, found.get("constraints"), state_env)
    form = form_override or attempt(_read_form, found.get("form"))
    central = attempt(_read_central, found.get("central"))
    if closure[1] is not None:
        attempt.errors.append(closure[1])
    closure = closure[0]
    attempt.raise_collected()
    warnings = _unused(declarations, states + (written if time is None else ()), inputs, disturbances,
                       "Wiener process" if time is not None else "disturbance")
    return Spec(name_node.value, description, constants, inputs, states, disturbances, initial, dependent,
                moments, outputs, form, source, top.location, warnings, constraints,
                parameters, time, initial_groups=initial_groups,
                central=central, inputs_location=found["inputs"][0].location if "inputs" in found else None,
                closure=closure)


def _closure_or_error(entry):
    """(ClosureDef or None, SpecError or None): its error joins the others collected below."""
    try:
        return read_closure(entry), None
    except SpecError as exc:
        return None, exc


def _standardised(states, shifts):
    """The updates with each disturbance w whose law reads inputs replaced by location + scale * w (w then
    has the family's standard law: read_laws.STANDARD_LAWS)."""
    if not shifts:
        return states
    mapping = {w: location + scale * w for w, (location, scale) in shifts.items()}
    return tuple(state if state.update is None else
                 replace(state, update=replace(state.update, expr=state.update.expr.xreplace(mapping)))
                 for state in states)


class _Attempts:
    """Run independent checks, keeping their SpecErrors (at most MAX_REPORTED) to raise together."""

    MAX_REPORTED = 20

    def __init__(self):
        self.errors: List[SpecError] = []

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


def _read_version(node: Node) -> None:
    scalar = as_scalar(node, "treeringc (the format version)")
    if scalar.value.strip() != str(FORMAT_VERSION):
        raise SpecError(scalar.location, f"unsupported spec format version '{scalar.value}'",
                        f"this treeringc reads format version {FORMAT_VERSION}")


def _read_constants(declarations: Declarations, entry, limits: Limits) -> Tuple[Tuple[str, sympy.Expr], ...]:
    """`constants:`, each a number or an expression of the constants above it."""
    if entry is None:
        return ()
    node = as_mapping(entry[1], "constants")
    values = {}
    for key, value in node.items:
        name = declared_name(key, "constant")
        declarations.declare(name, "constant", key.location)
        values[name] = parse_number(as_scalar(value, f"constant '{name}'"), values, limits, f"constant '{name}'")
    return tuple(values.items())


def _read_parameters(declarations: Declarations, entry, numbers, limits: Limits) -> Tuple[ParameterDef, ...]:
    """`parameters:`, a mapping of names to a default (a number) or {default: ..., description: ...}."""
    if entry is None:
        return ()
    node = as_mapping(entry[1], "parameters")
    result = []
    for key, value in node.items:
        name = declared_name(key, "parameter")
        what = f"the default of parameter '{name}'"
        description = ""
        if isinstance(value, Mapping):
            found = entries(value, ("default", "description"), f"parameter '{name}'", ("default",))
            description = description_of(found)
            value = found["default"][1]
        default = parse_number(as_scalar(value, what), numbers, limits, what,
                               Scope("numbers, pi and the declared constants"))
        declarations.declare(name, "parameter", key.location)
        result.append(ParameterDef(name, default, description, key.location))
    return tuple(result)


def _read_names(declarations: Declarations, entry, kind: str) -> Tuple[str, ...]:
    """A list of names of a `kind` (the inputs), each declared."""
    if entry is None:
        return ()
    node = as_sequence(entry[1], kind + "s")
    names = []
    for item in node.items:
        scalar = as_scalar(item, f"an {kind} name")
        name = declared_name(scalar, kind)
        declarations.declare(name, kind, scalar.location)
        names.append(name)
    return tuple(names)


def _read_form(entry) -> str:
    if entry is None:
        return "reduced"
    scalar = as_scalar(entry[1], "form")
    if scalar.value not in FORMS:
        raise SpecError(scalar.location, f"unknown form '{scalar.value}'", "forms: reduced, unreduced")
    return scalar.value


def _read_central(entry) -> Optional[bool]:
    if entry is None:
        return None     # not said: central coordinates wherever available
    scalar = as_scalar(entry[1], "central")
    value = scalar.value.strip().lower()
    if scalar.quoted or value not in ("true", "false"):
        raise SpecError(scalar.location, f"central must be true or false, not '{scalar.value}'",
                        "central: true propagates means and central moments (exact far from the origin)")
    return value == "true"


def _unused(declarations: Declarations, states, inputs, disturbances, noise_kind: str) -> Tuple[str, ...]:
    """Warnings for the inputs and noises that no state's update uses."""
    used = set()
    for state in states:
        used |= {s.name for s in state.update.expr.free_symbols}
    warnings = []
    for name in inputs:
        if name not in used:
            kind, location = declarations.names[name]
            warnings.append(f"{location}: warning: input '{name}' is never used")
    for name, law in disturbances:
        if name not in used:
            kind, location = declarations.names[name]
            warnings.append(f"{location}: warning: {noise_kind} '{name}' is never used")
    return tuple(warnings)
