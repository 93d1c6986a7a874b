"""What a spec asks of its moments: the moments to propagate, the outputs, and the chance constraints.

Takes the nodes under `moments:`, `outputs:` and `constraints:`, a ReadContext (treeringc.frontend.read_nodes) and
the states' symbols; gives the requested moments as `Located` monomials (moment groups expanded in order), the
`Outputs`, and each `ConstraintDef` with its violation normalised to read g > 0.
"""
from __future__ import annotations

from itertools import combinations_with_replacement
from math import comb
from typing import Dict, List, Tuple

import sympy

from ..errors import Location, SpecError
from ..options import raise_hint
from .expr import parse_condition, parse_expression, parse_number
from .read_nodes import ReadContext, as_mapping, as_scalar, as_sequence, declared_name, description_of, entries
from .spec_types import CONSTRAINT_KEYWORDS, ConstraintDef, Located, Outputs
from .yamltree import Mapping, Node


def read_monomial(ctx: ReadContext, node: Node, env, what: str) -> Located:
    """A product of states, such as x^2*y (written without E[...])."""
    scalar = as_scalar(node, what)
    text = scalar.value.strip()
    if text.startswith("E[") and text.endswith("]"):
        raise SpecError(scalar.location, f"write the moment {text} as {text[2:-1].strip()}",
                        "moments list products of states; E[...] is implied")
    return Located(parse_expression(scalar, env, ctx.limits, what, ctx.scope("states", ("state",))),
                   scalar.location, scalar.value)


def read_moments(ctx: ReadContext, node: Node, env) -> Tuple[Located, ...]:
    """Monomials and groups {order: k, of: [x, y, ...]} (every product of 1 to k of the variables)."""
    seq = as_sequence(node, "moments")
    if not seq.items:
        raise SpecError(seq.location, "moments must list at least one moment")
    items: List[Located] = []
    for item in seq.items:
        if isinstance(item, Mapping):
            found = entries(item, ("order", "of"), "a moment group", ("order", "of"))
            order_node = as_scalar(found["order"][1], "order")
            order = parse_number(order_node, {}, ctx.limits, "order")
            if not order.is_Integer or not 1 <= order <= ctx.limits.max_exponent:
                raise SpecError(order_node.location,
                                f"order must be an integer from 1 to {ctx.limits.max_exponent}")
            of = as_sequence(found["of"][1], "of")
            if not of.items:
                raise SpecError(of.location, "a moment group must list at least one variable in 'of'",
                                "e.g. {order: 2, of: [x, y]}")
            variables = [read_monomial(ctx, v, env, "a moment variable") for v in of.items]
            count = comb(len(variables) + int(order), int(order)) - 1
            if len(items) + count > ctx.limits.max_requested_moments:
                raise SpecError(item.location, f"moment group asks for {count} moments, more than the limit of "
                                               f"{ctx.limits.max_requested_moments} requested moments",
                                raise_hint("max_requested_moments"))
            for degree in range(1, int(order) + 1):
                for combo in combinations_with_replacement(variables, degree):
                    product = sympy.Mul(*[v.expr for v in combo])
                    items.append(Located(product, combo[0].location, "*".join(v.text for v in combo)))
        else:
            items.append(read_monomial(ctx, item, env, "a moment"))
    return tuple(items)


def read_outputs(ctx: ReadContext, entry, env) -> Outputs:
    if entry is None:
        return Outputs()
    node = as_mapping(entry[1], "outputs")
    found = entries(node, ("mean", "covariance"), "outputs")
    lists = {}
    for key in ("mean", "covariance"):
        if key in found:
            lists[key] = tuple(read_monomial(ctx, v, env, f"an outputs.{key} variable")
                               for v in as_sequence(found[key][1], f"outputs.{key}").items)
    return Outputs(lists.get("mean", ()), lists.get("covariance", ()))


CONSTRAINT_ORDERS = (2, 4)


def _constraint_order(found, what: str) -> int:
    """The `order:` of a constraint: the highest moment of g its bounds read (2 by default)."""
    if "order" not in found:
        return 2
    scalar = as_scalar(found["order"][1], f"the order of {what}")
    text = str(scalar.value).strip()
    if scalar.quoted or text not in {str(o) for o in CONSTRAINT_ORDERS}:
        raise SpecError(scalar.location, f"the order of {what} must be 2 or 4, not '{scalar.value}'",
                        "order 2 gives E[g] and Var[g] (Cantelli); order 4 adds E[g^3] and E[g^4] for the "
                        "order-4 bounds")
    return int(text)


def read_constraints(ctx: ReadContext, entry, state_env) -> Tuple[ConstraintDef, ...]:
    """name: {violated_if: CONDITION, args: [...], description: ..., order: 2 or 4} for each chance constraint."""
    if entry is None:
        return ()
    node = as_mapping(entry[1], "constraints")
    result = []
    seen: Dict[str, Location] = {}
    for key, value in node.items:
        name = declared_name(key, "constraint")
        if name in seen:
            raise SpecError(key.location, f"constraint '{name}' is declared twice")
        # C derives upper-case macro names (NAME_DISC_N_ARGS): 'disc' and 'Disc' would define one twice
        folded = next((other for other in seen if other.lower() == name.lower()), None)
        if folded is not None:
            other = seen[folded]
            raise SpecError(key.location, f"constraint '{name}' differs from constraint '{folded}' only in case",
                            f"'{folded}' is at line {other.line}, column {other.col}; constraint names must "
                            f"differ ignoring case (the C target derives upper-case macro names from them)")
        seen[name] = key.location
        what = f"constraint '{name}'"
        found = entries(as_mapping(value, what), ("violated_if", "args", "description", "order"), what,
                        ("violated_if",))
        args: List[str] = []
        env = {**ctx.constant_env, **state_env}
        if "args" in found:
            for item in as_sequence(found["args"][1], f"the args of {what}").items:
                scalar = as_scalar(item, "an argument name")
                arg = declared_name(scalar, "constraint argument")
                if arg in ctx.declarations.names or arg in args:
                    raise SpecError(scalar.location, f"argument '{arg}' of {what} is already declared",
                                    "arguments need names of their own")
                if arg in CONSTRAINT_KEYWORDS:
                    raise SpecError(scalar.location, f"argument name '{arg}' is a keyword of the generated "
                                    f"constraint functions", "choose another name")
                args.append(arg)
                env[arg] = sympy.Symbol(arg, real=True)
        description = description_of(found)
        scalar = as_scalar(found["violated_if"][1], f"violated_if of {what}")
        scope = ctx.scope("states, constants and the constraint's args", ("state", "constant"))
        left, operator, right = parse_condition(scalar, env, ctx.limits, f"violated_if of {what}", scope)
        violation = left - right if operator == ">" else right - left
        result.append(ConstraintDef(name, Located(violation, scalar.location, scalar.value), scalar.value,
                                    tuple(args), description, key.location, _constraint_order(found, what)))
    return tuple(result)
