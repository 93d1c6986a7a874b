"""TreeRing on the paper's car, and the basis contract (canonical order, names, budgets)."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from conftest import ROOT, system_of
from treeringc.cli import main
from treeringc.errors import NoClosureError
from treeringc.pipeline import Options

DUBINS = ROOT / "specs" / "dubins.yaml"
REQUESTED = ["x", "y", "x*y", "x^2", "y^2"]
# Section V-A of the paper: x[A] together with {c, s, v, v^2, xs, ys, xc, yc, s^2, c^2, cs, xvs, xvc, yvs, yvc}.
PAPER_REDUCED = set(REQUESTED) | {
    "cos(theta)", "sin(theta)", "v", "v^2", "x*sin(theta)", "y*sin(theta)", "x*cos(theta)", "y*cos(theta)",
    "sin(theta)^2", "cos(theta)^2", "cos(theta)*sin(theta)", "x*v*sin(theta)", "x*v*cos(theta)",
    "y*v*sin(theta)", "y*v*cos(theta)",
}
# Worked by hand from the un-reduced update forms: nothing factors, so every monomial stays joint.
HAND_UNREDUCED = set(REQUESTED) | {
    "cos(theta)", "sin(theta)", "v*cos(theta)", "v*sin(theta)", "x*cos(theta)", "x*sin(theta)",
    "y*cos(theta)", "y*sin(theta)", "x*v*cos(theta)", "x*v*sin(theta)", "y*v*cos(theta)", "y*v*sin(theta)",
    "cos(theta)^2", "cos(theta)*sin(theta)", "sin(theta)^2", "v*cos(theta)^2", "v*cos(theta)*sin(theta)",
    "v*sin(theta)^2", "v^2*cos(theta)^2", "v^2*cos(theta)*sin(theta)", "v^2*sin(theta)^2",
}


def test_reduced_completion_is_the_papers_20_moments():
    system = system_of(DUBINS)
    assert len(system.moments) == 20
    assert set(system.moments) == PAPER_REDUCED
    assert list(system.moments[:5]) == REQUESTED


def test_unreduced_completion_is_larger():
    system = system_of(DUBINS, Options(form="unreduced", central=False))
    assert set(system.moments) == HAND_UNREDUCED
    assert len(system.moments) == 26


def test_inferred_dependence_matches_the_papers_graph():
    """v is independent of (cos, sin) of theta: E[v^2 cos^2] factors in the update of x^2."""
    system = system_of(DUBINS)
    k = system.moments.index("x^2")
    factor_sets = {frozenset(system.moments[i] for i in t.factors) for t in system.updates[k]}
    assert factor_sets == {frozenset({"x^2"}), frozenset({"v^2", "cos(theta)^2"}), frozenset({"x*v*cos(theta)"})}


def test_requested_moments_come_first_in_spec_order():
    text = DUBINS.read_text().replace("moments: [x, y, x*y, x^2, y^2]", "moments: [y^2, x, sin(theta)]")
    system = system_of(text)
    assert system.moments[:3] == ("y^2", "x", "sin(theta)")


def test_a_state_named_x1_never_collides_with_the_moment_x_to_the_11():
    text = """
treeringc: 1
name: names
states:
  x: 0.5*x + w
  x1: 0.5*x1 + x
disturbances:
  w: {dist: normal, mean: 0, std: 1}
moments: [x^11, x1, x*x1]
"""
    system = system_of(text)
    assert len(set(system.moments)) == len(system.moments)
    assert "x^11" in system.moments and "x1" in system.moments
    assert system.exponents[system.moments.index("x1")] == (0, 1)
    assert system.exponents[system.moments.index("x^11")] == (11, 0)


def test_no_closure_stops_on_the_moment_budget_and_names_the_chain():
    text = """
treeringc: 1
name: squares
states:
  x: x^2 + w
disturbances:
  w: {dist: normal, mean: 0, std: 1}
moments: [x]
"""
    with pytest.raises(NoClosureError) as caught:
        system_of(text)
    message = caught.value.format()
    assert "x -> x^2 -> x^4" in message
    assert "test.yaml:" in message


def test_basis_json_holds_the_contract_fields():
    result = CliRunner().invoke(main, ["basis", str(DUBINS), "--format", "json", "--raw"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["moments"][:5] == REQUESTED
    assert data["form"] == "reduced"
    assert data["states"] == ["x", "y", "v", "cos(theta)", "sin(theta)"]
    values = {d["moment"]: d["value"] for d in data["disturbance_moments"]}
    assert values["E[w_v]"] == pytest.approx(10 / 1010, rel=1e-15)
    assert len(data["updates"]) == 20 and data["updates"][0]["moment"] == "x"


def test_basis_text_writes_coefficients_as_a_person_would():
    """x' = x + v cos(theta) gives E[x^2]' = E[x^2] + 2 E[x v cos] + E[v^2 cos^2] (v, theta independent
    of the noise): no 1.0*, no 2.0, no '+ -'."""
    from click.testing import CliRunner

    from treeringc.cli import main

    text = CliRunner().invoke(main, ["basis", str(ROOT / "specs" / "dubins.yaml"), "--raw"]).output
    assert "E[x^2]' = E[x^2] + E[v^2]*E[cos(theta)^2] + 2*E[x*v*cos(theta)]" in text
    assert "1.0*" not in text and "+ -" not in text and ".0*" not in text
    assert "- 0.03939397056403024*E[sin(theta)]" in text
