"""The dynamics of a spec: the states' updates, or the continuous-time section (`time:`, `wiener:`) and the SDE of
each state.

Takes the nodes under `states:`, `time:` and `wiener:` and a ReadContext (treeringc.frontend.read_nodes); gives a
`StateDef` per state (a discrete-time update x_{t+1}, or a drift and diffusion kept beside their Euler-Maruyama
step) and the `ContinuousTime` of the spec (None for a discrete-time spec). `read_time` declares the Wiener
processes.
"""
from __future__ import annotations

from typing import Optional

import sympy

from ..errors import SpecError, did_you_mean
from .expr import is_parametric, parse_expression
from .read_nodes import ReadContext, as_mapping, as_scalar, as_sequence, declared_name, entries
from .spec_types import DISCRETISATIONS, TIME_KEYS, ContinuousTime, Located, StateDef
from .yamltree import Mapping, Node, Scalar, kind_of


def read_time(ctx: ReadContext, entry, wiener_entry) -> Optional[ContinuousTime]:
    """`time: {continuous: true, dt: ..., discretise: ...}` and the names under `wiener:` (declared here)."""
    if entry is None:
        if wiener_entry is not None:
            raise SpecError(wiener_entry[0].location, "Wiener processes need a continuous-time spec",
                            "add time: {continuous: true, dt: 0.1, discretise: exact}")
        return None
    node = as_mapping(entry[1], "time")
    found = entries(node, TIME_KEYS, "time", TIME_KEYS)
    flag = as_scalar(found["continuous"][1], "time.continuous")
    if flag.quoted or flag.value.lower() not in ("true", "false"):
        raise SpecError(flag.location, f"time.continuous must be true or false, not '{flag.value}'")
    if flag.value.lower() == "false":
        raise SpecError(flag.location, "only continuous time is configured under `time`",
                        "a discrete-time spec has no time section: remove it")
    dt_node = as_scalar(found["dt"][1], "time.dt")
    dt = ctx.number(dt_node, "time.dt")
    if is_parametric(dt):
        raise SpecError(dt_node.location, "time.dt must be fixed at compile time, not a run-time parameter",
                        "give a number or an expression of constants")
    if not dt > 0:
        raise SpecError(dt_node.location, f"time.dt must be positive, not {dt}")
    method = as_scalar(found["discretise"][1], "time.discretise")
    if method.value not in DISCRETISATIONS:
        hint = did_you_mean(method.value, DISCRETISATIONS) or "discretisations: " + ", ".join(DISCRETISATIONS)
        raise SpecError(method.location, f"unknown discretisation '{method.value}'", hint)
    wiener = []
    if wiener_entry is not None:
        for item in as_sequence(wiener_entry[1], "wiener").items:
            scalar = as_scalar(item, "a Wiener process name")
            name = declared_name(scalar, "Wiener process")
            ctx.declare(name, "Wiener process", scalar.location)
            wiener.append((name, scalar.location))
    return ContinuousTime(dt, method.value, tuple(wiener), node.location, method.location)


def read_sde_state(ctx: ReadContext, name: str, key: Scalar, node: Node, time: ContinuousTime) -> StateDef:
    """{drift: f, diffusion: {W: g, ...}}, kept as the SDE and as its Euler-Maruyama step."""
    if not isinstance(node, Mapping):
        raise SpecError(node.location, f"state '{name}' of a continuous-time spec must be a mapping, not "
                        f"{kind_of(node)}", f"write {name}: {{drift: EXPR, diffusion: {{W: EXPR}}}}")
    found = entries(node, ("drift", "diffusion"), f"state '{name}'")
    scope = ctx.scope("states, inputs, constants and parameters", ("state", "input", "constant", "parameter"))
    drift = diffusion_node = None
    if "drift" in found:
        scalar = as_scalar(found["drift"][1], f"the drift of '{name}'")
        drift = Located(parse_expression(scalar, ctx.env, ctx.limits, f"the drift of '{name}'", scope),
                        scalar.location, scalar.value)
    diffusion = []
    if "diffusion" in found:
        diffusion_node = as_mapping(found["diffusion"][1], f"the diffusion of '{name}'")
        wiener = [w for w, _ in time.wiener]
        for w_key, value in diffusion_node.items:
            if w_key.value not in wiener:
                hint = did_you_mean(w_key.value, wiener) or (
                    "Wiener processes: " + ", ".join(wiener) if wiener else "declare it under `wiener:`")
                raise SpecError(w_key.location, f"'{w_key.value}' in the diffusion of '{name}' is not a "
                                "Wiener process", hint)
            what = f"the diffusion of '{name}' on {w_key.value}"
            scalar = as_scalar(value, what)
            diffusion.append((w_key.value, Located(parse_expression(scalar, ctx.env, ctx.limits, what, scope),
                                                   scalar.location, scalar.value)))
    step = ctx.env[name] + (drift.expr * time.dt if drift is not None else 0)
    for w, located in diffusion:
        step += located.expr * sympy.Symbol(w, real=True)
    where = diffusion[0][1] if diffusion else drift if drift is not None else None
    location = where.location if where is not None else node.location
    text = where.text if where is not None else name
    return StateDef(name, Located(step, location, text), key.location, drift, tuple(diffusion))


def read_discrete_update(ctx: ReadContext, node: Node, name: str) -> Located:
    if isinstance(node, Mapping) and any(k.value in ("drift", "diffusion") for k, _ in node.items):
        raise SpecError(node.location, f"state '{name}' has a drift/diffusion, which needs a continuous-time "
                        "spec", "add time: {continuous: true, dt: 0.1, discretise: exact} (or "
                        "euler-maruyama), or write the update x_{t+1} as one expression")
    return ctx.expression(node, f"update of state '{name}'")
