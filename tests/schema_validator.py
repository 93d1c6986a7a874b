"""A small draft-07 JSON Schema validator (the subset treeringc's schema uses) and the YAML 1.2 data an
editor's language server validates, so that the schema tests run without the `jsonschema` package.

The validator refuses any keyword it does not implement, so the schema cannot silently use more than is
checked here.
"""
from __future__ import annotations

import math
import re
from typing import Any, Iterator, List

from treeringc.frontend.yamltree import Mapping, Scalar, Sequence

_ANNOTATIONS = {"$schema", "$id", "title", "description", "definitions", "default", "examples"}
_IMPLEMENTED = {
    "type", "enum", "const", "pattern", "maxLength", "minLength", "minimum", "maximum", "exclusiveMinimum",
    "properties", "required", "additionalProperties", "propertyNames", "minProperties", "items", "minItems",
    "uniqueItems", "anyOf", "oneOf", "allOf", "not", "if", "then", "else", "$ref",
}

# YAML 1.2 core schema (what yaml-language-server and most editors use) for plain scalars.
_NULL = re.compile(r"^(?:null|Null|NULL|~|)$")
_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_INT = re.compile(r"^[-+]?[0-9]+$")
_OCT = re.compile(r"^0o[0-7]+$")
_HEX = re.compile(r"^0x[0-9a-fA-F]+$")
_FLOAT = re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$")
_INF = re.compile(r"^[-+]?\.(?:inf|Inf|INF)$")
_NAN = re.compile(r"^\.(?:nan|NaN|NAN)$")


def yaml12_data(node) -> Any:
    """The JSON data model of a located YAML tree under the YAML 1.2 core schema (keys become strings)."""
    if isinstance(node, Mapping):
        return {key.value: yaml12_data(value) for key, value in node.items}
    if isinstance(node, Sequence):
        return [yaml12_data(item) for item in node.items]
    assert isinstance(node, Scalar)
    text = node.value
    if node.quoted:
        return text
    if _NULL.match(text):
        return None
    if _BOOL.match(text):
        return text.lower() == "true"
    if _INT.match(text):
        return int(text)
    if _OCT.match(text):
        return int(text[2:], 8)
    if _HEX.match(text):
        return int(text[2:], 16)
    if _FLOAT.match(text):
        return float(text)
    if _INF.match(text):
        return -math.inf if text.startswith("-") else math.inf
    if _NAN.match(text):
        return math.nan
    return text


def _is_number(value) -> bool:
    # JSON has no NaN or infinity: such a value is no JSON number (nor anything else JSON knows)
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _type_matches(value, name: str) -> bool:
    return {
        "object": lambda: isinstance(value, dict),
        "array": lambda: isinstance(value, list),
        "string": lambda: isinstance(value, str),
        "boolean": lambda: isinstance(value, bool),
        "null": lambda: value is None,
        "number": lambda: _is_number(value),
        "integer": lambda: _is_number(value) and float(value).is_integer(),
    }[name]()


def _equal(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    return a == b


class Validator:
    def __init__(self, schema: dict):
        self.root = schema

    def resolve(self, ref: str) -> dict:
        assert ref.startswith("#/"), ref
        node = self.root
        for part in ref[2:].split("/"):
            node = node[part]
        return node

    def errors(self, value, schema=None, path: str = "$") -> Iterator[str]:
        schema = self.root if schema is None else schema
        unknown = set(schema) - _IMPLEMENTED - _ANNOTATIONS
        if unknown:
            raise NotImplementedError(f"schema keywords not implemented by the test validator: {unknown}")
        if "$ref" in schema:
            yield from self.errors(value, self.resolve(schema["$ref"]), path)
            return
        if "type" in schema:
            types = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
            if not any(_type_matches(value, t) for t in types):
                yield f"{path}: {value!r} is not of type {types}"
                return
        if "enum" in schema and not any(_equal(value, option) for option in schema["enum"]):
            yield f"{path}: {value!r} is not one of the allowed values"
        if "const" in schema and not _equal(value, schema["const"]):
            yield f"{path}: {value!r} is not {schema['const']!r}"
        if isinstance(value, str):
            if "pattern" in schema and not re.search(schema["pattern"], value):
                yield f"{path}: {value!r} does not match the pattern"
            if "maxLength" in schema and len(value) > schema["maxLength"]:
                yield f"{path}: {value!r} is too long"
            if "minLength" in schema and len(value) < schema["minLength"]:
                yield f"{path}: {value!r} is too short"
        if _is_number(value):
            if "minimum" in schema and value < schema["minimum"]:
                yield f"{path}: {value!r} is below the minimum"
            if "maximum" in schema and value > schema["maximum"]:
                yield f"{path}: {value!r} is above the maximum"
            if "exclusiveMinimum" in schema and value <= schema["exclusiveMinimum"]:
                yield f"{path}: {value!r} is not above {schema['exclusiveMinimum']}"
        if isinstance(value, dict):
            yield from self.object_errors(value, schema, path)
        if isinstance(value, list):
            if "items" in schema:
                for i, item in enumerate(value):
                    yield from self.errors(item, schema["items"], f"{path}[{i}]")
            if "minItems" in schema and len(value) < schema["minItems"]:
                yield f"{path}: fewer than {schema['minItems']} items"
            if schema.get("uniqueItems"):
                for i in range(len(value)):
                    if any(_equal(value[i], value[j]) for j in range(i)):
                        yield f"{path}: item {i} is a duplicate"
        yield from self.combinator_errors(value, schema, path)

    def object_errors(self, value: dict, schema: dict, path: str) -> Iterator[str]:
        for name in schema.get("required", ()):
            if name not in value:
                yield f"{path}: missing required property {name!r}"
        if "minProperties" in schema and len(value) < schema["minProperties"]:
            yield f"{path}: fewer than {schema['minProperties']} properties"
        properties = schema.get("properties", {})
        for key, item in value.items():
            if "propertyNames" in schema:
                yield from self.errors(key, schema["propertyNames"], f"{path} key {key!r}")
            if key in properties:
                yield from self.errors(item, properties[key], f"{path}.{key}")
            elif "additionalProperties" in schema:
                extra = schema["additionalProperties"]
                if extra is False:
                    yield f"{path}: additional property {key!r}"
                elif extra is not True:
                    yield from self.errors(item, extra, f"{path}.{key}")

    def combinator_errors(self, value, schema: dict, path: str) -> Iterator[str]:
        def ok(sub) -> bool:
            return not any(True for _ in self.errors(value, sub, path))

        if "allOf" in schema:
            for sub in schema["allOf"]:
                yield from self.errors(value, sub, path)
        if "anyOf" in schema and not any(ok(sub) for sub in schema["anyOf"]):
            yield f"{path}: {value!r} matches none of anyOf"
        if "oneOf" in schema and sum(ok(sub) for sub in schema["oneOf"]) != 1:
            yield f"{path}: {value!r} does not match exactly one of oneOf"
        if "not" in schema and ok(schema["not"]):
            yield f"{path}: {value!r} matches a forbidden schema"
        if "if" in schema:
            branch = schema.get("then") if ok(schema["if"]) else schema.get("else")
            if branch is not None:
                yield from self.errors(value, branch, path)


def schema_errors(schema: dict, value) -> List[str]:
    return list(Validator(schema).errors(value))
