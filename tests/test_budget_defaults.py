"""The default budget stops a degree-doubling update early, saying plainly that it has no closure (not after
the clock or the degree limit ran out); raised budgets keep searching up to their limits."""
from __future__ import annotations

import pytest

from conftest import system_of
from treeringc.errors import NoClosureError
from treeringc.pipeline import Options
from treeringc.algebra.treering import Budget

SQUARE = """\
treeringc: 1
name: square
states:
  x: x^2 + w
disturbances:
  w: {dist: normal, mean: 0, var: 1}
initial:
  x: 0
moments: [x]
"""


def test_degree_doubling_update_is_reported_early_as_having_no_closure():
    with pytest.raises(NoClosureError) as caught:
        system_of(SQUARE)
    message = caught.value.format()
    assert "the model has no finite moment closure: the update of 'x' contains x^2" in message
    assert "x -> x^2 -> x^4" in message
    assert "x^64" not in message and "--max-degree" not in message


def test_raised_degree_budget_searches_up_to_its_limit():
    with pytest.raises(NoClosureError) as caught:
        system_of(SQUARE, Options(budget=Budget(max_degree=128)))
    assert "within a moment of degree above 128" in caught.value.format()


def test_a_chain_that_vanishing_moments_cut_still_closes():
    """x' = x*y grows the degree structurally, but E[w] = 0 makes every moment past E[x*y] vanish."""
    text = SQUARE.replace("  x: x^2 + w\n", "  x: x*y\n  y: y*w\n").replace("  x: 0\n", "  x: 1\n  y: 1\n")
    system = system_of(text)
    assert set(system.moments) == {"x", "x*y"}
