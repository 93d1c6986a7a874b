"""Issue 30's messages: a budget stop says it was the budget unless the model's structure forces the degree
up; an SDE without a closure is blamed on its drift (exact and Euler-Maruyama alike)."""
import pytest

from treeringc import build_system, load_spec_text
from treeringc.errors import NoClosureError
from treeringc.options import Budget, Options

CUBIC = """treeringc: 1
name: cubic
time: {continuous: true, dt: 0.1, discretise: METHOD}
wiener: [W]
states:
  x: {drift: -x^3, diffusion: {W: 1}}
initial: {x: 0}
moments: [x, x^2]
"""
CAR = open(__import__("pathlib").Path(__file__).resolve().parent.parent / "specs" / "dubins.yaml").read()
MULTIPLE = """treeringc: 1
name: multiple
states:
  x: x + cos(8*theta)
  theta: theta + w
disturbances:
  w: {dist: normal, mean: 0, std: 0.1}
initial: {x: 0, theta: 0}
moments: [x, x^2]
"""


def error_of(text, **budget):
    """The diagnosis of a raw-moment compile (the counts below are of the raw basis)."""
    with pytest.raises(NoClosureError) as info:
        build_system(load_spec_text(text.encode(), "spec.yaml"), Options(central=False, budget=Budget(**budget)))
    return info.value.diagnostics[0]


@pytest.mark.parametrize("method", ["exact", "euler-maruyama"])
def test_an_sde_without_closure_is_blamed_on_its_drift(method):
    diagnostic = error_of(CUBIC.replace("METHOD", method))
    assert (diagnostic.location.line, diagnostic.location.col) == (6, 14)     # the drift, not `moments:`
    assert "contains x^3, which raises the degree of every moment of 'x'" in diagnostic.message
    assert "no finite moment closure" in diagnostic.message


def test_a_moment_budget_stop_on_a_model_that_closes_says_it_was_the_budget():
    diagnostic = error_of(CAR, max_moments=10)
    assert diagnostic.message.startswith("the completion stopped at the --max-moments limit (10) before the "
                                         "basis closed (12 moments so far, up to degree 3;")
    assert "keeps growing" not in diagnostic.message and "no finite" not in diagnostic.message
    assert diagnostic.hint.startswith("raise the limit with --max-moments")


def test_a_degree_budget_stop_on_a_model_that_closes_says_it_was_the_budget():
    diagnostic = error_of(MULTIPLE, max_degree=10)
    assert diagnostic.message.startswith("the completion stopped at the --max-degree limit (10)")
    assert "cos(theta)^16" in diagnostic.message
    system = build_system(load_spec_text(MULTIPLE.encode(), "spec.yaml"),
                          Options(central=False, budget=Budget(max_degree=16)))
    assert "cos(theta)^16" in system.moments      # it closes just above the degree that stopped it
