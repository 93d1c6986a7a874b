"""The default budget stops a degree-doubling update through the degree limit, not the clock."""
from __future__ import annotations

import pytest

from conftest import system_of
from treeringc.errors import NoClosureError
from treeringc.treering import Budget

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


def test_degree_doubling_update_hits_the_degree_limit():
    with pytest.raises(NoClosureError) as caught:
        system_of(SQUARE)
    message = str(caught.value.format() if hasattr(caught.value, "format") else caught.value)
    assert f"a moment of degree above {Budget().max_degree}" in message
    assert "x -> x^2 -> x^4" in message
