"""The `closure:` key of a spec: an opt-in approximate moment closure.

Takes the YAML entry of `closure:` (or None); gives a `ClosureDef` (method, order, where it was written), or
raises a SpecError at the offending node. `exact` (the default, also when the key is absent) is today's
behaviour: TreeRing completes the basis or refuses. The other methods are carried out by
treeringc/algebra/approximate.py.
"""
from __future__ import annotations

from typing import Optional

from ..errors import SpecError, did_you_mean
from .read_nodes import as_mapping, as_scalar, entries
from .spec_types import CLOSURE_KEYS, CLOSURE_METHODS, ClosureDef

MAX_SUBSTEPS = 10000     # more would only add rounding: RK4's error is far below the closure's long before


def read_closure(entry) -> Optional[ClosureDef]:
    """`closure: {method: M, order: K, taylor: N, substeps: S}` (N, S optional); None for no key or `method: exact` (then the
    other keys are not read)."""
    if entry is None:
        return None
    node = as_mapping(entry[1], "closure")
    found = entries(node, CLOSURE_KEYS, "closure", ("method",))
    method_node = as_scalar(found["method"][1], "the closure method")
    method = method_node.value.strip()
    if method not in CLOSURE_METHODS:
        hint = did_you_mean(method, CLOSURE_METHODS) or "methods: " + ", ".join(CLOSURE_METHODS)
        raise SpecError(method_node.location, f"unknown closure method '{method}'", hint)
    if method == "exact":
        return None
    if "order" not in found:
        raise SpecError(node.location, f"closure method '{method}' needs an order",
                        "add `order: K` (K >= 2: central moments up to order K are propagated, those above "
                        "are expressed through them)")
    order = _integer(found["order"][1], "the closure order", "order: K with K >= 2")
    if order < 2:
        raise SpecError(found["order"][1].location, f"closure order {order} is below 2",
                        "an approximate closure keeps at least the covariance: order >= 2")
    taylor = _optional(found, "taylor", "the Taylor degree", "taylor: N with N >= 1", 1, None,
                       "Taylor degree {} is below 1", "taylor: N >= 1 (the degree of cos/sin of a random angle "
                       "increment)")
    substeps = _optional(found, "substeps", "the RK4 substep count", "substeps: N with N >= 1", 1, MAX_SUBSTEPS,
                         "RK4 substep count {} is outside 1.." + str(MAX_SUBSTEPS),
                         "substeps: N >= 1 (the closed moment ODE's RK4 substeps per step of dt)")
    return ClosureDef(method, order, node.location, method_node.location, taylor, substeps)


def _optional(found, key: str, what: str, hint: str, low: int, high: Optional[int], message: str,
              range_hint: str) -> Optional[int]:
    """The integer under `key` (None when absent), refused at its node outside low..high (high None: unbounded)."""
    if key not in found:
        return None
    value = _integer(found[key][1], what, hint)
    if value < low or (high is not None and value > high):
        raise SpecError(found[key][1].location, message.format(value), range_hint)
    return value


def _integer(node, what: str, hint: str) -> int:
    scalar = as_scalar(node, what)
    text = scalar.value.strip()
    if scalar.quoted or not text.isdigit():
        raise SpecError(scalar.location, f"{what} must be an integer, not '{scalar.value}'", hint)
    return int(text)
