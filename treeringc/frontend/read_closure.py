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


def read_closure(entry) -> Optional[ClosureDef]:
    """`closure: {method: M, order: K}`; None for no key or `method: exact` (then `order` is not read)."""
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
    order_node = as_scalar(found["order"][1], "the closure order")
    text = order_node.value.strip()
    if order_node.quoted or not text.isdigit():
        raise SpecError(order_node.location, f"the closure order must be an integer, not '{order_node.value}'",
                        "order: K with K >= 2")
    order = int(text)
    if order < 2:
        raise SpecError(order_node.location, f"closure order {order} is below 2",
                        "an approximate closure keeps at least the covariance: order >= 2")
    return ClosureDef(method, order, node.location, method_node.location)
