"""Many states: lifting, dependence and ring construction are near-linear and never recurse on the number
of states (1000 states ended in RecursionError; 700 took 220 s). The scaling figures are measured by
bench/scale_states.py; here only that the cases compile, correctly, within a generous budget."""
from __future__ import annotations

import time

import numpy as np
import pytest

from conftest import RAW, import_generated
from treeringc import SpecError, build_system, load_spec_text
from treeringc.frontend.expr import Limits, parse_expression
from treeringc.frontend.yamltree import parse_yaml

GENEROUS_SECONDS = 240


def many_states(n: int, chained: bool) -> str:
    lines = []
    for i in range(n):
        coupling = f" + 0.1*x{i - 1}" if chained and i else ""
        lines.append(f"  x{i}: 0.5*x{i}{coupling} + w\n")
    initial = "".join(f"  x{i}: {1 + i % 3}\n" for i in range(n))
    return ("treeringc: 1\nname: many\nstates:\n" + "".join(lines)
            + "disturbances:\n  w: {dist: normal, mean: 0.25, std: 1}\n"
            + "initial:\n" + initial + "moments: [" + ", ".join(f"x{i}" for i in range(n)) + "]\n")


def test_1000_chained_states_compile_and_propagate_their_means(tmp_path):
    n, chained = 1000, True
    started = time.monotonic()
    spec = load_spec_text(many_states(n, chained).encode(), "many.yaml")
    system = build_system(spec, RAW)      # raw moments: the columns below are named x<i>
    assert time.monotonic() - started < GENEROUS_SECONDS
    assert len(system.moments) == n
    module = import_generated(system, tmp_path)
    trajectory = module.propagate(module.initial_moments(), steps=4)
    mean = np.array([1.0 + i % 3 for i in range(n)])
    for t in range(1, 5):
        mean = 0.5 * mean + (0.1 * np.concatenate([[0.0], mean[:-1]]) if chained else 0.0) + 0.25
        columns = [module.INDEX[f"x{i}"] for i in range(n)]
        np.testing.assert_allclose(trajectory[t, columns], mean, rtol=1e-13)


def test_deep_nesting_past_the_stack_is_a_clean_error():
    """With max_depth raised far past the default, Python's stack ends first: still a SpecError."""
    text = "(" * 5000 + "x" + ")" * 5000
    scalar = parse_yaml(f"v: '{text}'\n".encode(), "spec.yaml").items[0][1]
    import sympy

    with pytest.raises(SpecError, match="nests too deeply to parse"):
        parse_expression(scalar, {"x": sympy.Symbol("x")}, Limits(max_depth=100_000, max_length=20_000,
                                                                  max_nodes=100_000))
