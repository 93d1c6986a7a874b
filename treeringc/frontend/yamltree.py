"""Read YAML into a tree of located nodes, without YAML 1.1 typing.

Every scalar stays a string (numbers are read later through the expression parser, so `1e-3` is a number
and `010` an error). Tags, anchors, aliases, duplicate keys and multiple documents are rejected, so no
construction code runs and no alias bomb expands.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple, Union

import yaml
from yaml.composer import Composer
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import BaseResolver
from yaml.scanner import Scanner

from ..errors import Location, SpecError
from ..options import Limits, raise_hint

MAX_SPEC_BYTES = Limits.max_spec_bytes   # the default; --max-spec-bytes raises it
# A spec is at most four levels deep (spec > disturbances > law > probs); PyYAML composes recursively, so a
# file of 10**5 '[' would otherwise exhaust the stack.
MAX_YAML_DEPTH = 16
_STR = "tag:yaml.org,2002:str"
_SEQ = "tag:yaml.org,2002:seq"
_MAP = "tag:yaml.org,2002:map"
_BOOLEAN_OR_NULL = {
    "yes", "no", "true", "false", "on", "off", "null", "~", "",
}


@dataclass(frozen=True)
class Scalar:
    value: str
    location: Location
    quoted: bool
    # Where the text of `value` starts on its line, when it is single-line and maps 1:1 to the file.
    exact_columns: bool
    # For a single-line quoted scalar with escapes ('' or \x..): the file column of each character of `value`.
    columns: Optional[Tuple[int, ...]] = None
    # For a scalar over several lines (plain, | or >): the (line, column) of each character of `value`.
    positions: Optional[Tuple[Tuple[int, int], ...]] = None

    def at(self, offset: int) -> Location:
        if self.positions:
            line, col = self.positions[min(offset, len(self.positions) - 1)]
            return Location(self.location.file, line, col + (1 if offset >= len(self.positions) else 0))
        if self.columns:
            col = self.columns[offset] if offset < len(self.columns) else self.columns[-1] + 1
            return Location(self.location.file, self.location.line, col)
        return self.location.shifted(offset) if self.exact_columns else self.location

    @property
    def looks_boolean_or_null(self) -> bool:
        return not self.quoted and self.value.lower() in _BOOLEAN_OR_NULL


@dataclass(frozen=True)
class Mapping:
    items: Tuple[Tuple[Scalar, "Node"], ...]
    location: Location


@dataclass(frozen=True)
class Sequence:
    items: Tuple["Node", ...]
    location: Location


Node = Union[Scalar, Mapping, Sequence]


def kind_of(node: Node) -> str:
    return {Scalar: "a scalar", Mapping: "a mapping", Sequence: "a list"}[type(node)]


class _PlainResolver(BaseResolver):
    """Resolves nothing: plain scalars are strings, so explicit tags stand out."""

    def resolve(self, kind, value, implicit):
        if kind is yaml.ScalarNode:
            return _STR
        if kind is yaml.SequenceNode:
            return _SEQ
        return _MAP


class _Loader(Reader, Scanner, Parser, Composer, _PlainResolver):
    def __init__(self, stream, filename):
        self._filename = filename
        Reader.__init__(self, stream)
        Scanner.__init__(self)
        Parser.__init__(self)
        Composer.__init__(self)
        _PlainResolver.__init__(self)

    def compose_node(self, parent, index):
        event = self.peek_event()
        self._depth = getattr(self, "_depth", 0) + 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise SpecError(_loc(self._filename, event.start_mark),
                                f"YAML nests deeper than {MAX_YAML_DEPTH} levels")
            return self._compose_checked(event, parent, index)
        finally:
            self._depth -= 1

    def _compose_checked(self, event, parent, index):
        if isinstance(event, yaml.AliasEvent):
            raise SpecError(_loc(self._filename, event.start_mark),
                            "YAML aliases are not allowed in a spec", "write the value out in full")
        if getattr(event, "anchor", None) is not None:
            raise SpecError(_loc(self._filename, event.start_mark),
                            f"YAML anchors are not allowed in a spec (found '&{event.anchor}')")
        tag = getattr(event, "tag", None)
        if tag is not None and tag != "!":
            # Even the standard tags (!!str, !!int, ...) are refused: one way to write each value.
            shown = "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") else tag
            raise SpecError(_loc(self._filename, event.start_mark),
                            f"YAML tag '{shown}' is not allowed in a spec",
                            "specs are plain data: remove the tag (quote the value if it must stay text)")
        return Composer.compose_node(self, parent, index)


    def compose_mapping_node(self, anchor):
        """PyYAML's, checking each key as it arrives: a file of 10**5 repeated keys fails at the second one
        instead of after composing them all."""
        start_event = self.get_event()
        node = yaml.MappingNode(_MAP, [], start_event.start_mark, None, flow_style=start_event.flow_style)
        seen = {}
        while not self.check_event(yaml.MappingEndEvent):
            key = self.compose_node(node, None)
            if isinstance(key, yaml.ScalarNode):
                first = seen.get(key.value)
                if first is not None:
                    location = _loc(self._filename, key.start_mark)
                    if key.style in ("'", '"'):
                        location = location.shifted(1)
                    raise SpecError(location, f"duplicate key '{key.value}'",
                                    f"first given at line {first.line}, column {first.col}")
                start = _loc(self._filename, key.start_mark)
                seen[key.value] = start.shifted(1) if key.style in ("'", '"') else start
            node.value.append((key, self.compose_node(node, key)))
        node.end_mark = self.get_event().end_mark
        return node


def _loc(filename: str, mark) -> Location:
    return Location(filename, mark.line + 1, mark.column + 1)


def parse_yaml(data: bytes, filename: str, max_bytes: int = MAX_SPEC_BYTES) -> Node:
    """Parse one YAML document (at most `max_bytes` long) into located nodes; every problem is a SpecError."""
    origin = Location(filename, 1, 1)
    if len(data) > max_bytes:
        raise SpecError(origin, f"spec is larger than the limit of {max_bytes} bytes", raise_hint("max_spec_bytes"))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise SpecError(Location(filename, line, col), "spec is not valid UTF-8") from None
    if text.startswith("\ufeff"):
        text = text[1:]
    text, restore = _yaml12_breaks(text)
    loader = None
    try:
        loader = _Loader(text, filename)  # the reader checks for forbidden characters right here
        node = loader.get_single_node()
    except yaml.composer.ComposerError as exc:
        mark = exc.problem_mark or exc.context_mark
        raise SpecError(_loc(filename, mark), "a spec holds exactly one YAML document") from None
    except yaml.reader.ReaderError as exc:
        code = exc.character if isinstance(exc.character, int) else ord(exc.character)
        raise SpecError(_position(filename, text, exc.position),
                        f"character U+{code:04X} is not allowed in a YAML file",
                        "remove control characters from the spec") from None
    except yaml.MarkedYAMLError as exc:
        raise _syntax_error(exc, filename) from None
    finally:
        if loader is not None:
            loader.dispose()
    if node is None:
        raise SpecError(origin, "spec is empty")
    return _convert(node, filename, source_lines(text), text, restore)


# PyYAML reads YAML 1.1, where NEL, LINE SEPARATOR and PARAGRAPH SEPARATOR break lines; YAML 1.2 (what
# editors and every other tool count) does not. They are handed to PyYAML as private-use stand-ins, so that
# its line numbers are the file's, and put back in scalar values.
_NOT_BREAKS = {"\u0085": "\ue085", "\u2028": "\ue028", "\u2029": "\ue029"}


def _yaml12_breaks(text: str):
    if not any(ch in text for ch in _NOT_BREAKS) or any(ch in text for ch in _NOT_BREAKS.values()):
        return text, None
    return text.translate(str.maketrans(_NOT_BREAKS)), str.maketrans({v: k for k, v in _NOT_BREAKS.items()})


def source_lines(text: str):
    """The file's lines as YAML 1.2 counts them: broken at LF, CRLF and CR only (not at U+2028 or U+0085)."""
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def _position(filename: str, text: str, offset: int) -> Location:
    line = text.count("\n", 0, offset) + 1
    return Location(filename, line, offset - (text.rfind("\n", 0, offset) + 1) + 1)


def _syntax_error(exc, filename: str) -> SpecError:
    """PyYAML's message at the most useful mark: where an unterminated construct started."""
    problem = exc.problem or exc.context or "invalid YAML"
    context = exc.context or ""
    if exc.context_mark is not None and "end of stream" in problem and context.startswith("while scanning a quoted"):
        return SpecError(_loc(filename, exc.context_mark), "YAML syntax: unterminated quoted string",
                         f"the closing quote is missing (the file ends at line {exc.problem_mark.line + 1})")
    mark = exc.problem_mark or exc.context_mark
    where = _loc(filename, mark) if mark else Location(filename, 1, 1)
    hint = None
    if "'\\t'" in problem:
        problem, hint = "a tab character cannot start a token", "indent YAML with spaces, not tabs"
    elif exc.context_mark is not None and context.startswith("while "):
        start = exc.context_mark
        hint = f"{context[len('while '):]} that started at line {start.line + 1}, column {start.column + 1}"
    return SpecError(where, f"YAML syntax: {problem}", hint)


def _convert(node, filename: str, lines, text: str = "", restore=None) -> Node:
    location = _loc(filename, node.start_mark)
    if isinstance(node, yaml.ScalarNode):
        value = node.value if restore is None else node.value.translate(restore)
        quoted = node.style in ("'", '"')
        exact = node.start_mark.line == node.end_mark.line and node.style in (None, "'", '"')
        columns = positions = None
        if exact and quoted:
            span = _source_span(lines, node)
            inner = span[1:-1]
            if ("''" in inner if node.style == "'" else "\\" in inner):
                exact = False
                columns = _escaped_columns(span, node.style, node.start_mark.column + 1, value)
        elif node.start_mark.line != node.end_mark.line and node.style in (None, "|", ">") and text:
            positions = _multiline_positions(text, node, value)
        if quoted:
            location = location.shifted(1)
        return Scalar(value, location, quoted, exact, columns, positions)
    if isinstance(node, yaml.SequenceNode):
        return Sequence(tuple(_convert(item, filename, lines, text, restore) for item in node.value), location)
    items = []
    seen = {}
    for key_node, value_node in node.value:
        key = _convert(key_node, filename, lines, text, restore)
        if not isinstance(key, Scalar):
            raise SpecError(key.location, "mapping keys must be plain names")
        if key.value in seen:
            first = seen[key.value]
            raise SpecError(key.location, f"duplicate key '{key.value}'",
                            f"first given at line {first.line}, column {first.col}")
        seen[key.value] = key.location
        items.append((key, _convert(value_node, filename, lines, text, restore)))
    return Mapping(tuple(items), location)


def _multiline_positions(text: str, node, value: str) -> Optional[Tuple[Tuple[int, int], ...]]:
    """(line, column) in the file of each character of a plain, literal or folded scalar over several lines.

    Such a scalar's value holds its non-blank characters in file order; only the whitespace between them
    (indentation, line breaks, folding) differs. Each non-blank character is matched to the next one in the
    file, skipping whitespace only; a blank takes the position after the previous character. None when the
    characters do not line up (then errors point at the scalar's start)."""
    start, end = node.start_mark.index, node.end_mark.index
    line, col = node.start_mark.line + 1, node.start_mark.column + 1
    i = start
    if node.style in ("|", ">"):                 # skip the header line (| or > and its indicators)
        while i < end and text[i] != "\n":
            i += 1
            col += 1
    positions: list = []
    previous = (line, col)
    for ch in value:
        if ch in " \t\n":
            positions.append(previous)
            continue
        while i < end and text[i] != ch:
            if text[i] not in " \t\r\n":
                return None
            if text[i] == "\n":
                line, col = line + 1, 1
            else:
                col += 1
            i += 1
        if i >= end:
            return None
        positions.append((line, col))
        previous = (line, col + 1)
        i += 1
        col += 1
    return tuple(positions) if positions else None


_ESCAPE_LENGTH = {"x": 4, "u": 6, "U": 10}


def _escaped_columns(span: str, style: str, first_col: int, value: str) -> Optional[Tuple[int, ...]]:
    """The 1-based file column of each character of a quoted scalar's value; `span` starts at the quote at
    column `first_col`. None if the escapes do not map one-to-one (then errors point at the scalar)."""
    columns, i = [], 1
    while i < len(span) - 1:
        columns.append(first_col + i)
        if style == "'":
            i += 2 if span[i:i + 2] == "''" else 1
        elif span[i] == "\\":
            i += _ESCAPE_LENGTH.get(span[i + 1: i + 2], 2)
        else:
            i += 1
    return tuple(columns) if columns and len(columns) == len(value) else None


def _source_span(lines, node) -> str:
    line = lines[node.start_mark.line] if node.start_mark.line < len(lines) else ""
    return line[node.start_mark.column: node.end_mark.column]


def content_digest(node: Node) -> str:
    """sha256 of what a spec says, not how it is laid out: comments, quoting, flow or block style and
    indentation do not change it, so editing a comment leaves generated files (which quote the digest)
    byte-identical and build tools rebuild nothing downstream."""
    import hashlib
    import json

    def plain(n: Node):
        if isinstance(n, Scalar):
            return n.value
        if isinstance(n, Sequence):
            return [plain(item) for item in n.items]
        return {"mapping": [[key.value, plain(value)] for key, value in n.items]}

    text = json.dumps(plain(node), ensure_ascii=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("ascii")).hexdigest()
