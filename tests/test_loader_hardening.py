"""The loader under hostile numbers and input: exact numbers stay small, undecidable signs are decided
numerically, standard input is read no further than the size limit."""
from __future__ import annotations

import sys
import time
import types

import pytest
import sympy

from error_catalog import law, spec
from treeringc import SpecError, load_spec, load_spec_text
from treeringc.frontend.expr import decide_sign
from treeringc.frontend.yamltree import MAX_SPEC_BYTES


def load(text: str):
    return load_spec_text(text.encode(), "spec.yaml")


class _EndlessStdin:
    """Standard input that never ends (/dev/zero): read() without a bound would never return."""

    def __init__(self):
        self.requests = []

    def read(self, size=-1):
        self.requests.append(size)
        if size is None or size < 0:
            raise AssertionError("standard input read without a bound")
        return b"\0" * size


def test_standard_input_is_read_no_further_than_the_limit(monkeypatch):
    endless = _EndlessStdin()
    monkeypatch.setattr(sys, "stdin", types.SimpleNamespace(buffer=endless))
    with pytest.raises(SpecError, match=f"larger than the limit of {MAX_SPEC_BYTES} bytes"):
        load_spec("-")
    assert endless.requests == [MAX_SPEC_BYTES + 1]


@pytest.mark.parametrize("text, sign", [
    ("cos(1)^2 + sin(1)^2 - 1", 0), ("1 + cos(1)^2 + sin(1)^2 - 1", 1), ("pi - 314159265358979/10^14", 1),
    ("314159265358979/10^14 - pi", -1), ("-(cos(2)^2 + sin(2)^2)", -1), ("0", 0), ("-1/3", -1),
])
def test_signs_sympy_cannot_decide_are_decided_numerically(text, sign):
    from treeringc.frontend.expr import parse_number
    from treeringc.frontend.yamltree import parse_yaml

    scalar = parse_yaml(f"v: {text}\n".encode(), "spec.yaml").items[0][1]
    assert decide_sign(parse_number(scalar, {})) == sign


def test_a_parameter_that_is_exactly_one_numerically_is_accepted():
    variance = dict(load(law("{dist: normal, std: 2*(cos(1)^2 + sin(1)^2)}")).disturbances)["w"]["var"]
    assert abs(float(variance) - 4.0) < 1e-15


def test_chained_constants_load_in_linear_time():
    """10000 constants, each built from the previous one (its exact rational grows by a bit a line), load
    within a generous budget (30000 took > 300 s when every constant was converted through a float;
    bench/scale_states.py measures the growth)."""
    lines = "".join(f"  c{i}: c{i - 1}/2 + 1/3\n" for i in range(1, 10000))
    started = time.monotonic()
    loaded = load(spec(extra="constants:\n  c0: 1\n" + lines))
    assert time.monotonic() - started < 120
    assert dict(loaded.constants)["c9999"] == sympy.Rational(2, 3) + sympy.Rational(1, 3) / 2 ** 9999


def test_squared_constants_stop_at_the_size_limit_quickly():
    lines = "".join(f"  c{i}: c{i - 1}*c{i - 1}\n" for i in range(1, 40))
    started = time.monotonic()
    with pytest.raises(SpecError, match="would need more than 65536 bits"):
        load(spec(extra="constants:\n  c0: 1.0000001\n" + lines))
    assert time.monotonic() - started < 30
