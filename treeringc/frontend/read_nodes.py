"""What every section reader of a spec shares: typed access to YAML nodes and the context of declared names.

Takes nodes of treeringc.frontend.yamltree; gives them checked for kind (`as_mapping`, `as_sequence`,
`as_scalar`, `entries`, `declared_name`, `description_of`), a `Declarations` registry that refuses a name
declared twice (or twice but for case), and a `ReadContext` (limits, declarations, constant values, parameter
defaults, the expression environment) through which the readers parse numbers and expressions. Every failure is
a SpecError at the node's FILE:LINE:COL.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import sympy

from ..errors import Location, SpecError, did_you_mean
from .expr import Limits, Scope, parse_expression, parse_number
from .names import check_identifier
from .spec_types import Located
from .yamltree import Mapping, Node, Scalar, Sequence, kind_of


def as_mapping(node: Node, what: str) -> Mapping:
    if not isinstance(node, Mapping):
        raise SpecError(node.location, f"{what} must be a mapping, not {kind_of(node)}")
    return node


def as_sequence(node: Node, what: str) -> Sequence:
    if not isinstance(node, Sequence):
        raise SpecError(node.location, f"{what} must be a list, not {kind_of(node)}")
    return node


def as_scalar(node: Node, what: str) -> Scalar:
    if not isinstance(node, Scalar):
        raise SpecError(node.location, f"{what} must be a single value, not {kind_of(node)}")
    return node


def entries(node: Mapping, allowed, what: str, required=()) -> Dict[str, Tuple[Scalar, Node]]:
    """The entries of `node` by key name, each (key, value); unknown keys and missing required ones refused."""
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


def declared_name(key: Scalar, what: str) -> str:
    """The text of `key` as the name of a new `what`, checked to be a usable identifier."""
    if what == "state" and key.value.endswith("'") and key.value[:-1].isidentifier():
        raise SpecError(key.location, f"state name '{key.value}' has a prime",
                        f"drop the prime: `{key.value[:-1]}: ...` gives the state's next value")
    if key.looks_boolean_or_null:
        raise SpecError(key.location, f"'{key.value}' as {what} name is read by YAML as a boolean or null",
                        f"quote it: \"{key.value}\"")
    check_identifier(key.value, key.location, what)
    return key.value


def description_of(found: Dict[str, Tuple[Scalar, Node]]) -> str:
    """The optional `description:` entry of a mapping read by `entries` ("" without one)."""
    if "description" in found:
        return as_scalar(found["description"][1], "description").value
    return ""


ARTICLES = {"state": "a state", "input": "an input", "disturbance": "a disturbance", "constant": "a constant",
            "Wiener process": "a Wiener process", "parameter": "a parameter"}


class Declarations:
    """Every name the spec declares, with its kind and place, in the order of declaration."""

    def __init__(self):
        self.names: Dict[str, Tuple[str, Location]] = {}
        self._folded: Dict[str, str] = {}
        self._scopes: Dict[Tuple[str, Tuple[str, ...]], Scope] = {}

    def declare(self, name: str, kind: str, location: Location) -> None:
        if name in self.names:
            other_kind, other = self.names[name]
            raise SpecError(location, f"'{name}' is already declared as {other_kind}",
                            f"first declared at line {other.line}, column {other.col}")
        if name == "pi":
            raise SpecError(location, "'pi' is predefined and cannot be declared")
        # Backends may derive upper-case macro names, and files may land on case-insensitive file systems.
        other_name = self._folded.get(name.lower())
        if other_name is not None:
            other_kind, other = self.names[other_name]
            raise SpecError(location, f"{kind} '{name}' differs from {other_kind} '{other_name}' only in case",
                            f"'{other_name}' is at line {other.line}, column {other.col}; names must differ "
                            f"ignoring case")
        self._folded[name.lower()] = name
        self.names[name] = (kind, location)

    def scope(self, label: str, allowed_kinds) -> Scope:
        """Explains names declared in the spec but not usable where they appear. Built once per kind of field
        and kept: a scope first asked for while names are still being declared (time.dt) keeps the names
        declared by then."""
        key = (label, tuple(allowed_kinds))
        if key not in self._scopes:
            self._scopes[key] = Scope(label, {name: ARTICLES[kind] for name, (kind, _) in self.names.items()
                                              if kind not in allowed_kinds},
                                      runtime=self.runtime_names(), states=self.state_names())
        return self._scopes[key]

    def runtime_names(self) -> frozenset:
        """Names known when the step runs: inputs and parameters (run-time coefficients are built of them)."""
        return frozenset(name for name, (kind, _) in self.names.items() if kind in ("input", "parameter"))

    def state_names(self) -> frozenset:
        return frozenset(name for name, (kind, _) in self.names.items() if kind == "state")


@dataclass(frozen=True)
class ReadContext:
    """What the section readers parse against. `env` (every state, input and disturbance symbol beside the
    constants and parameters) is None until every name is declared."""

    limits: Limits
    declarations: Declarations
    constant_env: Dict[str, sympy.Expr]                 # constants by value, parameters as symbols
    parameter_defaults: Dict[sympy.Symbol, sympy.Expr]
    env: Optional[Dict[str, sympy.Expr]] = field(default=None)
    expands: bool = False        # an approximate closure expands smooth functions of states (expr.Scope.expands)

    def scope(self, label: str, allowed_kinds) -> Scope:
        return self.declarations.scope(label, allowed_kinds)

    def declare(self, name: str, kind: str, location: Location) -> None:
        self.declarations.declare(name, kind, location)

    def number(self, node: Node, what: str) -> sympy.Expr:
        return parse_number(as_scalar(node, what), self.constant_env, self.limits, what,
                            self.scope("numbers, pi, the declared constants and parameters",
                                       ("constant", "parameter")))

    def input_number(self, node: Node, what: str) -> sympy.Expr:
        """A law key of a disturbance: a number, or a run-time coefficient that may read inputs (then the
        law is rewritten as location + scale x a standard one, treeringc.frontend.read_laws.standardised)."""
        inputs = {name: symbol for name, symbol in (self.env or {}).items()
                  if self.declarations.names.get(name, ("",))[0] == "input"}
        if not inputs:
            return self.number(node, what)
        scope = self.scope("numbers, pi, the declared constants, parameters and inputs",
                           ("constant", "parameter", "input"))
        value = parse_expression(as_scalar(node, what), {**self.constant_env, **inputs}, self.limits, what, scope)
        if value.free_symbols & set(inputs.values()):
            return value
        return self.number(node, what)

    def expression(self, node: Node, what: str) -> Located:
        value = as_scalar(node, what)
        scope = Scope(runtime=self.declarations.runtime_names(), states=self.declarations.state_names(),
                      expands=self.expands)
        return Located(parse_expression(value, self.env, self.limits, what, scope), value.location, value.value,
                       value)
