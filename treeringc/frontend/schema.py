"""The spec format as a draft-07 JSON Schema, for editors (`# yaml-language-server: $schema=...`).

Built from the loader's own tables (top-level keys, required keys, forms, distribution families and their
parameters, name rules), so the two cannot drift; tests check both directions (every spec in specs/
validates, every invalid spec of the test catalogue that the schema can see is rejected by both).

A schema sees the YAML 1.2 data an editor sees, not the text: it cannot parse expressions, cross-reference
names, or tell `010` (YAML 1.2: the integer 10) from `10`. Those checks stay with the loader; the patterns
below reject the characters and tokens the expression grammar never accepts.
"""
from __future__ import annotations

import json
from typing import Dict, List

from ..laws.distributions import FAMILIES
from .names import (C_HEADERS, CXX_GLOBAL_NAMES, GRAMMAR_NAMES, MAX_NAME_LENGTH, POSIX_HEADERS, PREDEFINED_MACROS,
                    PYTHON_MODULES, RESERVED_FIXED, STATE_RESERVED)
from .spec import (CLOSURE_METHODS, DISCRETISATIONS, FORMAT_VERSION, FORMS, REQUIRED_KEYS, TIME_KEYS,
                   TOP_LEVEL_KEYS)

SCHEMA_ID = "https://treeringc.github.io/schema/spec-v1.json"

# The tokens of the expression grammar (treeringc.expr): numbers without separators or octal look-alikes
# are checked by the loader; here a number may not run into a letter, '_' or '.'.
_NUMBER = r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?(?![A-Za-z0-9_.])"
_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_OPERATOR = r"(?:\*\*|[-+*/^(),])"
EXPRESSION_PATTERN = rf"^\s*(?:(?:{_NUMBER}|{_NAME}|{_OPERATOR})\s*)+$"
NAME_PATTERN = r"^(?!.*__)[A-Za-z][A-Za-z0-9_]*$"
SPEC_NAME_PATTERN = r"^(?!.*__)[a-z][a-z0-9_]*$"

_DESCRIPTIONS = {
    "treeringc": "Spec format version (always 1).",
    "name": "Lower-case identifier: prefixes generated symbols and names the output files.",
    "description": "Free text, copied into comments of the generated code (made safe there).",
    "constants": "Named numbers usable in every numeric field and expression.",
    "parameters": "Run-time parameters: names with default values (a number, or {default, description}). "
                  "Usable wherever a constant is (updates, laws), except in exponents; the generated code takes "
                  "their values at run time.",
    "inputs": "Names of the run-time inputs u (known at each step, not random).",
    "time": "Continuous time: {continuous: true, dt: STEP, discretise: exact | euler-maruyama}; the states "
            "are then an Ito SDE.",
    "wiener": "Names of independent standard Wiener processes (continuous-time specs only).",
    "states": "Each state's update x_{t+1} = f(x_t, w_t, u_t): a polynomial expression, cos/sin allowed. In a "
              "continuous-time spec: {drift: f, diffusion: {W: g, ...}} for dx = f dt + sum g dW.",
    "disturbances": "Each disturbance w_t (independent across steps) and its law. The keys of a normal, laplace, "
                     "uniform or point law may read inputs (location + scale x the standard law).",
    "initial": "Initial law of each state (a number is a point mass), or, under a group name, a joint law of "
               "several states: {dist: mvnormal, of: [...], mean: [...], cov: [[...], ...]} or {dist: mixture, "
               "of: [...], components: [{weight: , mean: , cov: }, ...]}.",
    "dependent": "Groups of states that are not independent at t = 0 (the others are).",
    "moments": "The moments to propagate: monomials of states, or {order: k, of: [...]} for all up to order k.",
    "outputs": "Variables whose mean and covariance the generated code returns.",
    "constraints": "Chance constraints: each a polynomial condition 'EXPR > 0' or 'EXPR < 0' under which it is "
                   "violated, of the states and its run-time args; the generated code bounds its risk.",
    "form": "reduced (factor independent parts, the default) or unreduced.",
    "central": "true: propagate means and central moments, exact far from the origin; false: raw moments "
               "E[x^a...] (the paper's form). Not given: central wherever available (raw, with a note, for an "
               "exact SDE step with inputs inside its matrix). The CLI's --central/--raw overrides it.",
    "closure": "An opt-in approximate moment closure (docs/spec-format.md, Approximate closures): {method: exact | zero | normal | "
               "lognormal | gamma, order: K, taylor: N}. exact (the default) completes the basis or refuses; the others "
               "propagate central moments up to order K and express those above through them, labelled in "
               "every output (lognormal, gamma: positive states only).",
}


def _number() -> dict:
    return {"anyOf": [{"type": "number"}, {"type": "string", "pattern": EXPRESSION_PATTERN}],
            "description": "A number, or an expression of numbers, pi, constants and parameters "
                           "(e.g. pi/2, 1e-3, 2*sigma)."}


def _positive() -> dict:
    return {"anyOf": [{"type": "number", "exclusiveMinimum": 0},
                      {"type": "string", "pattern": EXPRESSION_PATTERN}],
            "description": "A positive number (or an expression of numbers, pi, constants and parameters, "
                           "positive at the parameters' defaults and checked at run time)."}


def _family_schema(family) -> dict:
    properties: Dict[str, dict] = {"dist": {"const": family.name}}
    for param in family.params:
        if param.is_list:
            item = {"$ref": "#/definitions/number"}
            if param.name == "probs":
                item = {"anyOf": [{"type": "number", "minimum": 0, "maximum": 1},
                                  {"type": "string", "pattern": EXPRESSION_PATTERN}]}
            properties[param.name] = {"type": "array", "items": item, "minItems": 1}
        else:
            properties[param.name] = {"$ref": "#/definitions/positive" if param.positive
                                      else "#/definitions/number"}
    then: dict = {
        "properties": properties,
        "additionalProperties": False,
        "required": ["dist"] + [p.name for p in family.params if p.required],
    }
    for group in family.alternatives:
        then["oneOf"] = [{"required": [name]} for name in group]
    return {"if": {"properties": {"dist": {"const": family.name}}, "required": ["dist"]}, "then": then}


def _law() -> dict:
    return {
        "description": "A law: {dist: FAMILY, parameters...}, or a number for a point mass. Families: "
                       + "; ".join(f"{f.name} ({f.summary})" for f in FAMILIES.values()) + ".",
        "anyOf": [
            {"$ref": "#/definitions/number"},
            {"type": "object", "required": ["dist"],
             "properties": {"dist": {"enum": list(FAMILIES)}},
             "allOf": [_family_schema(f) for f in FAMILIES.values()]},
        ],
    }


def _joint_law() -> dict:
    vector = {"type": "array", "items": {"$ref": "#/definitions/number"}, "minItems": 1}
    matrix = {"type": "array", "items": vector, "minItems": 1,
              "description": "The covariance matrix of the states in `of`, row by row: symmetric and positive "
                             "semi-definite (checked by the loader; entries of an mvnormal may be parameters, "
                             "then checked at the defaults and at run time)."}
    of = {"type": "array", "items": {"$ref": "#/definitions/name"}, "minItems": 1, "uniqueItems": True,
          "description": "The states the law is over, in the order of mean and cov."}
    return {
        "description": "A joint initial law of the states in `of`: a multivariate normal (mean and cov entries "
                       "may be run-time parameters), or a mixture of them (numbers only; weights positive, "
                       "summing to 1).",
        "oneOf": [
            {"type": "object", "additionalProperties": False, "required": ["dist", "of", "mean", "cov"],
             "properties": {"dist": {"const": "mvnormal"}, "of": of, "mean": vector, "cov": matrix}},
            {"type": "object", "additionalProperties": False, "required": ["dist", "of", "components"],
             "properties": {"dist": {"const": "mixture"}, "of": of, "components": {
                 "type": "array", "minItems": 1, "items": {
                     "type": "object", "additionalProperties": False, "required": ["weight", "mean", "cov"],
                     "properties": {"weight": {"$ref": "#/definitions/positive"}, "mean": vector,
                                    "cov": matrix}}}}},
        ],
    }


def spec_schema() -> dict:
    """The JSON Schema (draft-07) of the spec format, as plain data."""
    reserved: List[str] = sorted(RESERVED_FIXED)
    expression = {"anyOf": [{"type": "number"}, {"type": "string", "pattern": EXPRESSION_PATTERN}],
                  "description": "An expression: + - * / ^ (or **), parentheses, cos(...), sin(...), pi, "
                                 "numbers and declared names."}
    properties = {
        "treeringc": {"enum": [FORMAT_VERSION, str(FORMAT_VERSION)]},
        "name": {"type": "string", "pattern": SPEC_NAME_PATTERN, "maxLength": MAX_NAME_LENGTH,
                 "not": {"enum": sorted(set(reserved) | PYTHON_MODULES | C_HEADERS | POSIX_HEADERS
                                                    | PREDEFINED_MACROS | CXX_GLOBAL_NAMES)}},
        "description": {"type": "string"},
        "constants": {"type": "object", "propertyNames": {"$ref": "#/definitions/name"},
                      "additionalProperties": {"$ref": "#/definitions/number"}},
        "parameters": {"type": "object", "propertyNames": {"$ref": "#/definitions/name"},
                       "additionalProperties": {"anyOf": [
                           {"$ref": "#/definitions/number"},
                           {"type": "object", "required": ["default"], "additionalProperties": False,
                            "properties": {"default": {"$ref": "#/definitions/number"},
                                           "description": {"type": "string"}}}]}},
        "inputs": {"type": "array", "items": {"$ref": "#/definitions/name"}, "uniqueItems": True},
        "time": {"type": "object", "required": list(TIME_KEYS), "additionalProperties": False, "properties": {
            "continuous": {"const": True}, "dt": {"$ref": "#/definitions/positive"},
            "discretise": {"enum": list(DISCRETISATIONS)}}},
        "wiener": {"type": "array", "items": {"$ref": "#/definitions/name"}, "uniqueItems": True},
        "states": {"type": "object", "minProperties": 1, "propertyNames": {"$ref": "#/definitions/state_name"},
                   "additionalProperties": {"anyOf": [{"$ref": "#/definitions/expression"},
                                                      {"$ref": "#/definitions/sde_state"}]}},
        "disturbances": {"type": "object", "propertyNames": {"$ref": "#/definitions/name"},
                         "additionalProperties": {"$ref": "#/definitions/law"}},
        "initial": {"type": "object", "propertyNames": {"$ref": "#/definitions/name"},
                    "additionalProperties": {"anyOf": [{"$ref": "#/definitions/law"},
                                                       {"$ref": "#/definitions/joint_law"}]}},
        "dependent": {"type": "array", "items": {"type": "array", "items": {"$ref": "#/definitions/name"},
                                                  "uniqueItems": True}},
        "moments": {"type": "array", "minItems": 1, "items": {"anyOf": [
            {"$ref": "#/definitions/expression"},
            {"type": "object", "required": ["order", "of"], "additionalProperties": False,
             "properties": {"order": {"type": "integer", "minimum": 1},
                            "of": {"type": "array", "minItems": 1, "items": {"$ref": "#/definitions/expression"}}}},
        ]}},
        "outputs": {"type": "object", "additionalProperties": False, "properties": {
            "mean": {"type": "array", "items": {"$ref": "#/definitions/expression"}},
            "covariance": {"type": "array", "items": {"$ref": "#/definitions/expression"}},
        }},
        "constraints": {"type": "object", "propertyNames": {"$ref": "#/definitions/name"},
                        "additionalProperties": {
                            "type": "object", "required": ["violated_if"], "additionalProperties": False,
                            "properties": {
                                "violated_if": {"type": "string", "pattern": "^[^<>]*[<>][^<>=][^<>]*$",
                                                "description": "EXPR > 0 or EXPR < 0: when the constraint is "
                                                               "violated."},
                                "args": {"type": "array", "items": {"$ref": "#/definitions/name"},
                                         "uniqueItems": True,
                                         "description": "Run-time arguments (obstacle centres, radii...), "
                                                        "entering polynomially."},
                                "order": {"enum": [2, 4],
                                          "description": "The highest moment of g the risk bounds read: 2 "
                                                         "(Cantelli) or 4 (adds E[g^3], E[g^4] for the "
                                                         "order-4 bounds)."},
                                "description": {"type": "string"}}}},
        "form": {"enum": list(FORMS)},
        "central": {"type": "boolean"},
        "closure": {"type": "object", "required": ["method"], "additionalProperties": False, "properties": {
            "method": {"enum": list(CLOSURE_METHODS)}, "order": {"type": "integer", "minimum": 2},
            "taylor": {"type": "integer", "minimum": 1},
            "substeps": {"type": "integer", "minimum": 1, "maximum": 10000,
                         "description": "discretise: exact: RK4 substeps per step of the closed moment ODE "
                                        "(default 4)."}}},
    }
    assert tuple(properties) == TOP_LEVEL_KEYS, "every top-level key of the loader has a schema"
    for key, text in _DESCRIPTIONS.items():
        properties[key]["description"] = text
    return {
        "$schema": "http://json-schema.org/draft-07/schema#",
        "$id": SCHEMA_ID,
        "title": "treeringc spec",
        "description": "A stochastic (trigonometric) polynomial system for treeringc "
                       "(https://github.com/treeringc/treeringc).",
        "type": "object",
        "required": list(REQUIRED_KEYS),
        "additionalProperties": False,
        "properties": properties,
        # continuous time: drift/diffusion states, Wiener processes and no disturbances; discrete: the opposite
        "if": {"required": ["time"]},
        "then": {"not": {"required": ["disturbances"]},
                 "properties": {"states": {"additionalProperties": {"$ref": "#/definitions/sde_state"}}}},
        "else": {"not": {"required": ["wiener"]},
                 "properties": {"states": {"additionalProperties": {"$ref": "#/definitions/expression"}}}},
        "definitions": {
            "name": {"type": "string", "pattern": NAME_PATTERN, "maxLength": MAX_NAME_LENGTH,
                     "not": {"enum": sorted(GRAMMAR_NAMES)},
                     "description": "An ASCII identifier of at most 32 characters other than cos, sin and pi "
                                    "(and without leading or double underscores)."},
            "state_name": {"type": "string", "pattern": NAME_PATTERN, "maxLength": MAX_NAME_LENGTH,
                           "not": {"enum": sorted(STATE_RESERVED)},
                           "description": "A name (see `name`) that is no Python keyword either: the generated "
                                          "initial_moments takes states as keyword arguments (beside its own `states` and `params`)."},
            "number": _number(),
            "positive": _positive(),
            "expression": expression,
            "law": _law(),
            "joint_law": _joint_law(),
            "sde_state": {"type": "object", "additionalProperties": False,
                          "description": "dx = drift dt + sum over W of diffusion[W] dW (Ito).",
                          "properties": {"drift": {"$ref": "#/definitions/expression"},
                                         "diffusion": {"type": "object",
                                                       "propertyNames": {"$ref": "#/definitions/name"},
                                                       "additionalProperties": {"$ref": "#/definitions/expression"}}}},
        },
    }


def schema_text() -> str:
    """The schema as `treeringc schema` prints it and docs/spec.schema.json stores it."""
    return json.dumps(spec_schema(), indent=2, sort_keys=False) + "\n"
