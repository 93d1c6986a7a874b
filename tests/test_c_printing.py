"""The pieces of C/C++ printing: literals, string literals and balanced sums."""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given, strategies as st

from treeringc.backends.c.printer import CPrinter
from treeringc.backends.shared.c_family import balanced_lines, c_string
from treeringc.backends.cpp.printer import CppPrinter


def test_literals():
    double, single, generic = CPrinter(), CPrinter("float"), CppPrinter()
    assert [double.literal(v) for v in (2.0, 0.1, 1e-05, 0.0)] == ["2.0", "0.1", "1e-05", "0.0"]
    assert [single.literal(v) for v in (2.0, 0.1, 0.9843239551243831)] == ["2.0f", "0.1f", "0.984324f"]
    assert generic.literal(0.25) == "Scalar(0.25)"
    assert single.function_name("cos") == "cosf" and double.function_name("sin") == "sin"


@given(st.floats(min_value=1e-30, max_value=1e30))
def test_float_literals_round_trip_to_the_same_float(value):
    text = CPrinter("float").literal(value)
    assert text.endswith("f") and ("." in text or "e" in text)
    assert np.float32(float(text[:-1])) == np.float32(value)


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_double_literals_round_trip(value):
    assert float(CPrinter().literal(abs(value))) == abs(value)


def test_string_literals_escape_everything_unsafe():
    assert c_string('a"b\\c??=\n\u00e9') == '"a\\"b\\\\c\\?\\?=\\012\\303\\251"'


@given(st.lists(st.tuples(st.sampled_from("+-"), st.integers(1, 1000)), min_size=1, max_size=40))
def test_balanced_sums_keep_the_value_and_have_logarithmic_depth(terms):
    lines = balanced_lines([(sign, str(value)) for sign, value in terms])
    text = " ".join(line.strip() for line in lines)
    expected = sum(value if sign == "+" else -value for sign, value in terms)
    assert eval(text) == expected   # integers only: exact, whatever the association
    depth = level = 0
    for ch in text:
        level += ch == "("
        level -= ch == ")"
        depth = max(depth, level)
    assert depth <= max(0, math.ceil(math.log2(len(terms))) - 1)
    assert len(lines) == len(terms)   # one term per line
