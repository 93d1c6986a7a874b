"""Fuzzing: whatever the input, the loader returns a Spec or raises TreeringcError (never another
exception), quickly. Bounded (modest max_examples, a deadline) so the suite stays fast."""
from __future__ import annotations

import os
import time

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from error_catalog import CASES, spec
from test_schema import VALID
from treeringc import Spec, TreeringcError, build_system, load_spec_text
from treeringc.errors import SpecError
from treeringc.pipeline import Options
from treeringc.algebra.treering import Budget
from treeringc.frontend.yamltree import Mapping, Scalar, Sequence, parse_yaml

# TREERINGC_FUZZ_EXAMPLES=5000 for a long local run
EXAMPLES = int(os.environ.get("TREERINGC_FUZZ_EXAMPLES", "120"))
FUZZ = settings(max_examples=EXAMPLES, deadline=3000, suppress_health_check=[HealthCheck.too_slow], database=None)
TIME_BOUND = 3.0  # seconds for one load, far above the milliseconds a load takes

_TOKENS = ["x", "w", "u", "k", "pi", "cos", "sin", "E", "I", "gamma", "__import__", "open", "lambda", "for", "f",
           "0", "1", "2", "010", "1e-3", "2.5E+4", ".5", "1e400", "1_000", "64", "65", "10**10", ".nan", ".inf",
           "+", "-", "*", "/", "^", "**", "(", ")", ",", ".", "[", "]", "'", '"', ":", "=", "{", "}", "#", " ",
           "\t", "\\", "\u202e", "\x00", "é"]
expression_texts = st.one_of(
    st.lists(st.sampled_from(_TOKENS), max_size=25).map("".join),
    st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=40),
)

_SEEDS = [spec(), spec(extra="inputs: [u]\nconstants: {k: 0.5}\n")] + list(VALID.values()) + [
    c.text.replace("§", "") for c in CASES if len(c.text) < 2000]


def _within_bound(function, *args):
    started = time.monotonic()
    try:
        return function(*args)
    finally:
        assert time.monotonic() - started < TIME_BOUND


def _loads_or_raises_own_error(data: bytes):
    try:
        result = _within_bound(load_spec_text, data, "fuzz.yaml")
    except TreeringcError as exc:
        assert exc.diagnostics and all(d.location.line >= 1 and d.location.col >= 1 for d in exc.diagnostics)
        exc.format()  # formatting (with the source excerpt) never fails either
        return None
    assert isinstance(result, Spec)
    return result


def _quoted(text: str) -> str:
    """A YAML double-quoted scalar holding `text` exactly (the expression reaches the parser unchanged)."""
    escaped = "".join(f"\\u{ord(ch):04x}" if not ch.isprintable() else "\\\\" if ch == "\\" else '\\"' if ch == '"'
                      else ch for ch in text)
    return '"' + escaped + '"'


@FUZZ
@given(expression_texts)
def test_fuzzed_expressions_load_or_raise_treeringc_error(text):
    states = "states:\n  x: " + _quoted(text) + "\n"
    _loads_or_raises_own_error(spec(head="treeringc: 1\nname: demo\nconstants: {k: 2}\ninputs: [u]\n",
                                    states=states).encode())


@FUZZ
@given(expression_texts, st.sampled_from(["mean", "std", "low", "alpha", "values"]))
def test_fuzzed_numeric_fields_load_or_raise_treeringc_error(text, key):
    _loads_or_raises_own_error(spec(disturbances="disturbances:\n  w: {dist: normal, " + key + ": "
                                    + _quoted(text) + "}\n").encode())


_mutation = st.tuples(st.sampled_from(["delete", "insert", "duplicate", "swap"]), st.integers(0, 10**6),
                      st.integers(1, 12), st.sampled_from(_TOKENS + ["\n", "  ", ": ", "- ", "---\n", "&a ", "*a",
                                                                     "!!python/name:os.system ", "? ", "|\n"]))


def _mutate(text: str, mutations) -> str:
    for kind, position, length, token in mutations:
        position = position % (len(text) + 1)
        if kind == "delete":
            text = text[:position] + text[position + length:]
        elif kind == "insert":
            text = text[:position] + token + text[position:]
        elif kind == "duplicate":
            text = text[:position] + text[position:position + length] * 2 + text[position + length:]
        else:
            lines = text.split("\n")
            i, j = position % len(lines), (position + length) % len(lines)
            lines[i], lines[j] = lines[j], lines[i]
            text = "\n".join(lines)
    return text


@FUZZ
@given(st.sampled_from(_SEEDS), st.lists(_mutation, min_size=1, max_size=4))
def test_mutated_specs_load_or_raise_treeringc_error(seed, mutations):
    _loads_or_raises_own_error(_mutate(seed, mutations).encode("utf-8", errors="surrogatepass"))


@settings(max_examples=max(EXAMPLES // 3, 1), deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None)
@given(st.sampled_from(_SEEDS), st.lists(_mutation, max_size=2))
def test_mutated_specs_that_load_compile_or_raise_treeringc_error(seed, mutations):
    """Past the loader too (lifting, dependence, TreeRing with small budgets), only TreeringcError escapes."""
    loaded = _loads_or_raises_own_error(_mutate(seed, mutations).encode())
    if loaded is None:
        return
    try:
        build_system(loaded, Options(budget=Budget(max_moments=60, max_seconds=2.0, max_degree=12)))
    except TreeringcError:
        pass


@FUZZ
@given(st.one_of(st.binary(max_size=400),
                 st.sampled_from(_SEEDS).flatmap(
                     lambda seed: st.binary(max_size=8).flatmap(
                         lambda junk: st.integers(0, len(seed)).map(
                             lambda i: seed.encode()[:i] + junk + seed.encode()[i:])))))
def test_raw_bytes_parse_to_located_nodes_or_raise_spec_error(data):
    try:
        node = _within_bound(parse_yaml, data, "fuzz.yaml")
    except SpecError as exc:
        assert exc.location.line >= 1 and exc.location.col >= 1
        return
    stack = [node]
    while stack:
        item = stack.pop()
        assert isinstance(item, (Scalar, Mapping, Sequence))
        if isinstance(item, Scalar):
            assert isinstance(item.value, str)
        elif isinstance(item, Mapping):
            stack += [k for k, _ in item.items] + [v for _, v in item.items]
        else:
            stack += list(item.items)
