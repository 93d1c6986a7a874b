"""`treeringc verify`: exact moments against Monte Carlo of the original system, the linearisation, the plot.

The Monte Carlo oracle is independent of the compiler (it evaluates the spec's own expressions with fresh
samples); the samplers and the linearisation are checked against closed forms here too.
"""
from __future__ import annotations

import json
import math
import re
from fractions import Fraction

import numpy as np
import pytest
import sympy
from click.testing import CliRunner

from conftest import SPECS, system_of
from treeringc import build_system, load_spec, load_spec_text
from treeringc.tools import verify
from treeringc.cli import main
from treeringc.laws.distributions import mixed_moment
from treeringc.tools.linearise import linearise
from treeringc.pipeline import Options
from treeringc.tools.simulate import Scenario, evaluate, law_mean_variance, sample_law

SAMPLES, STEPS, SEED = 20_000, 20, 1
DUBINS = next(p for p in SPECS if p.name == "dubins.yaml")

# Every law family, an input inside and outside cos/sin, an angle, a state without initial law.
FAMILIES = """
treeringc: 1
name: families
inputs: [u]
states:
  a: 0.9*a + w1 + u
  b: 0.5*b + w2*a + w3
  phi: phi + 0.1*u + w4
  c: c + cos(phi)*w5 + w6*sin(phi + u)
disturbances:
  w1: {dist: uniform, low: -1, high: 2}
  w2: {dist: gamma, shape: 2, scale: 0.5}
  w3: {dist: exponential, rate: 2}
  w4: {dist: laplace, loc: 0.1, scale: 0.2}
  w5: {dist: discrete, values: [-1, 0, 2], probs: [0.25, 0.25, 0.5]}
  w6: {dist: beta, alpha: 2, beta: 3}
initial:
  a: {dist: normal, mean: 1, var: 0.5}
  b: {dist: uniform, low: 0, high: 1}
  phi: {dist: normal, mean: 0, std: 0.3}
moments: [a, b, c, a^2, b^2, a*b, c^2]
outputs: {covariance: [a, c]}
"""


def input_rows(spec, steps):
    """Deterministic, varying inputs: row t, column i = 0.3 sin(0.7 t + i)."""
    t = np.arange(steps)[:, None]
    return 0.3 * np.sin(0.7 * t + np.arange(len(spec.inputs))[None, :])


def scenario_for(spec, steps=STEPS):
    """Inputs for specs that have them; --point 0.25 for states without an initial law."""
    laws = dict(spec.initial)
    point = tuple((name, 0.25) for name in spec.state_names if name not in laws)
    return Scenario(steps, input_rows(spec, steps) if spec.inputs else None, point)


def write_inputs(path, spec, steps):
    rows = input_rows(spec, steps)
    path.write_text(",".join(spec.inputs) + "\n" + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows))
    return path


def run_cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


# --- the verdict on correct systems --------------------------------------------------------------------

@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_verify_passes_on_every_spec(path):
    spec = load_spec(str(path))
    report = verify.run(spec, system_of(path), scenario_for(spec), SAMPLES, SEED)
    assert report.passed, verify.format_report(report)
    assert report.z.shape == (STEPS + 1, len(report.moments))


@pytest.mark.parametrize("form", ["reduced", "unreduced"])
def test_verify_passes_for_every_law_family_with_inputs_and_points(form):
    spec = load_spec_text(FAMILIES.encode(), "families.yaml")
    system = system_of(FAMILIES, Options(form=form))
    report = verify.run(spec, system, Scenario(STEPS, input_rows(spec, STEPS), (("c", 0.5),)), SAMPLES, SEED)
    assert report.passed, verify.format_report(report)
    assert [v.name for v in report.variables] == ["a", "c"]


def test_cli_passes_on_dubins():
    result = run_cli("verify", DUBINS, "--steps", STEPS, "--samples", SAMPLES)
    assert result.exit_code == 0, result.output
    assert "PASS: worst |z|" in result.output.splitlines()[-1]
    assert "cost: exact propagation" in result.output


def test_cli_reads_inputs_csv_and_points(tmp_path):
    spec_path = tmp_path / "families.yaml"
    spec_path.write_text(FAMILIES)
    spec = load_spec(str(spec_path))
    csv_path = write_inputs(tmp_path / "u.csv", spec, STEPS)
    out = tmp_path / "r.json"
    result = run_cli("verify", spec_path, "--raw", "--inputs", csv_path, "--point", "c=0.5", "--samples", 5000,
                     "--json", out)
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    assert data["steps"] == STEPS and data["passed"]
    assert data["exact"][0][data["moments"].index("c")] == 0.5


# --- a wrong system fails, naming the moment -------------------------------------------------------------

def perturb_first_coefficient(source: str, moment: str, factor: float) -> str:
    """Multiply the first literal of `moment`'s update in generated Python by `factor`, in both copies of
    the update (`step` on batches, `_step_one` on one trajectory)."""
    blocks = list(re.finditer(rf"\n *# {re.escape(moment)}\n *(?:out\[\.\.\., \d+\] = )?\(\n", source))
    assert len(blocks) == 2, f"no update blocks for {moment}"
    for block in reversed(blocks):
        literal = re.compile(r"\d+\.\d+(?:e[-+]?\d+)?").search(source, block.end())
        value = float(literal.group()) * factor
        source = source[:literal.start()] + repr(value) + source[literal.end():]
    return source


def test_perturbed_module_fails_and_names_the_moment():
    spec = load_spec(str(DUBINS))
    system = system_of(DUBINS)
    source = verify.generated_source(system)
    wrong = perturb_first_coefficient(source, "v^2", 3.0)       # E[w_v^2] tripled in the update of E[v^2]
    assert wrong != source
    module = verify.load_module(wrong, system.name)
    report = verify.run(spec, system, scenario_for(spec), SAMPLES, SEED, module=module)
    assert not report.passed
    t, k = report.worst
    assert report.moments[k] == "v^2"
    assert verify.verdict(report).startswith("FAIL: worst |z|") and "(v^2 at t = " in verify.verdict(report)
    # The same seed with the right module passes: the failure is the coefficient, not the sample.
    assert verify.run(spec, system, scenario_for(spec), SAMPLES, SEED).passed


def test_cli_module_option_exits_1_on_a_wrong_file(tmp_path):
    system = system_of(DUBINS)
    good = tmp_path / "good.py"
    good.write_text(verify.generated_source(system))
    bad = tmp_path / "bad.py"
    bad.write_text(perturb_first_coefficient(verify.generated_source(system), "v^2", 3.0))
    assert run_cli("verify", DUBINS, "--raw", "--module", good, "--steps", STEPS).exit_code == 0
    result = run_cli("verify", DUBINS, "--raw", "--module", bad, "--steps", STEPS)
    assert result.exit_code == 1, result.output
    verdict_line = result.output.splitlines()[-1]
    assert verdict_line.startswith("FAIL: worst |z|") and "(v^2 at t = " in verdict_line


def test_cli_module_with_another_basis_is_a_user_error(tmp_path):
    other = tmp_path / "unreduced.py"
    other.write_text(verify.generated_source(system_of(DUBINS, Options(form="unreduced"))))
    result = run_cli("verify", DUBINS, "--module", other)
    assert result.exit_code == 2
    assert f"{other}:1:1: error: module's MOMENTS differ" in result.output


# --- reproducibility --------------------------------------------------------------------------------------

def test_same_seed_same_json_and_another_seed_differs(tmp_path):
    paths = [tmp_path / f"{i}.json" for i in range(3)]
    for path, seed in zip(paths, (7, 7, 8)):
        assert run_cli("verify", DUBINS, "--steps", 10, "--samples", 2000, "--seed", seed,
                       "--json", path).exit_code == 0

    def without_timing(path):
        data = json.loads(path.read_text())
        assert set(data["timing"]) == {"exact_seconds", "load_seconds", "monte_carlo_seconds"}
        del data["timing"]
        return data

    first, second, other = map(without_timing, paths)
    assert first == second
    assert first["monte_carlo"] != other["monte_carlo"] and first["exact"] == other["exact"]
    spec = load_spec(str(DUBINS))
    report = verify.run(spec, build_system(spec), Scenario(10), 2000, 7)     # the CLI's default coordinates
    assert json.loads(verify.as_json(report, include_timing=False)) == first


# --- the pieces against closed forms ------------------------------------------------------------------------

LAWS = """
treeringc: 1
name: laws
states: {x: x + n + u + b + g + e + l + d}
disturbances:
  n: {dist: normal, mean: -0.5, var: 2}
  u: {dist: uniform, low: -1, high: 3}
  b: {dist: beta, alpha: 2, beta: 5}
  g: {dist: gamma, shape: 3, scale: 0.5}
  e: {dist: exponential, rate: 4}
  l: {dist: laplace, loc: 1, scale: 0.3}
  d: {dist: discrete, values: [-2, 1, 5], probs: [0.2, 0.5, 0.3]}
initial: {x: 0}
moments: [x]
"""


@pytest.mark.parametrize("name", ["n", "u", "b", "g", "e", "l", "d"])
def test_samplers_match_characteristic_function_moments(name):
    law = dict(load_spec_text(LAWS.encode(), "laws.yaml").disturbances)[name]
    draws = sample_law(law, np.random.default_rng(3), 200_000)
    for k in (1, 2, 3):
        exact = float(mixed_moment(law, k))
        values = draws ** k
        assert abs(values.mean() - exact) < 5 * values.std() / math.sqrt(draws.size), (k, exact)
    c = draws.mean()
    mean, var = law_mean_variance(law)
    assert mean == pytest.approx(float(mixed_moment(law, 1)), rel=1e-12, abs=1e-15)
    assert var == pytest.approx(float(mixed_moment(law, 2)) - mean ** 2, rel=1e-12)
    assert abs(c - mean) < 5 * math.sqrt(var / draws.size)
    trig = float(mixed_moment(law, 0, ((Fraction(1), 1, 0),)))
    assert abs(np.cos(draws).mean() - trig) < 5 * np.cos(draws).std() / math.sqrt(draws.size)


def test_evaluate_matches_sympy():
    x, y = sympy.symbols("x y", real=True)
    exprs = [x ** 3 - 2 * x * y + sympy.Rational(1, 3), sympy.cos(x + sympy.pi / 4) * sympy.sin(2 * y) ** 2,
             sympy.cos(sympy.Rational(1, 10)) * x - y ** 2 / 7, x * sympy.pi]
    for expr in exprs:
        for xv, yv in ((0.3, -1.2), (2.0, 0.5)):
            expected = float(expr.subs({x: xv, y: yv}))
            assert evaluate(expr, {"x": np.array([xv]), "y": np.array([yv])})[0] == pytest.approx(expected, rel=1e-13)


LINEAR = """
treeringc: 1
name: linear
states: {x: 0.8*x + 0.3*y + w, y: 0.5*y + 2*v}
disturbances:
  w: {dist: normal, mean: 1, var: 0.25}
  v: {dist: uniform, low: 0, high: 1}
initial: {x: {dist: normal, mean: 2, var: 1}, y: 1}
moments: [x, y, x^2, y^2, x*y]
outputs: {covariance: [x, y]}
"""


def test_linearisation_is_exact_on_a_linear_system():
    """For linear dynamics the linearised recursion is exact: mean and covariance from a direct closed form."""
    spec = load_spec_text(LINEAR.encode(), "linear.yaml")
    lin = linearise(spec, Scenario(6))
    a = np.array([[0.8, 0.3], [0.0, 0.5]])
    mean, cov = np.array([2.0, 1.0]), np.diag([1.0, 0.0])
    for t in range(7):
        assert np.allclose(lin.mean[t], mean) and np.allclose(lin.covariance[t], cov)
        mean = a @ mean + np.array([1.0, 1.0])          # E[w] = 1, 2 E[v] = 1
        cov = a @ cov @ a.T + np.diag([0.25, 4 / 12])   # Var[w], 4 Var[v]
    report = verify.run(spec, system_of(LINEAR), Scenario(6), 5000, SEED)
    for var in report.variables:
        assert np.allclose(var.lin_mean, var.exact_mean) and np.allclose(var.lin_variance, var.exact_variance)


def test_bonferroni_threshold_and_sample_size_formula():
    scipy_stats = pytest.importorskip("scipy.stats")
    for k in (1, 100, 10_000):
        assert verify.bonferroni_threshold(k) == pytest.approx(scipy_stats.norm.isf(1e-3 / k / 2), rel=1e-9)
    assert verify.samples_needed(3.0, 0.01) == pytest.approx(2e4)   # Gaussian: 2 / r^2
    # The formula itself: the relative standard error of a Gaussian sample variance is sqrt(2 / N).
    draws = np.random.default_rng(5).normal(size=(4000, 500))
    assert np.std(draws.var(axis=1, ddof=1)) == pytest.approx(math.sqrt(2 / 500), rel=0.05)


def test_progress_is_reported_once_per_step():
    calls = []
    spec = load_spec(str(DUBINS))
    verify.run(spec, system_of(DUBINS), Scenario(5), 200, SEED, progress=calls.append)
    assert calls == [1] * 5


# --- user errors -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("content, where, message", [
    ("u,q\n1,2\n", "1:3", "column 'q' is not an input"),
    ("u\n1\nabc\n", "3:1", "'abc' is not a number"),
    ("u\n1\n", "1:1", "inputs file has 1 rows but --steps is 3"),
])
def test_bad_inputs_file(tmp_path, content, where, message):
    spec_path = tmp_path / "families.yaml"
    spec_path.write_text(FAMILIES)
    csv_path = tmp_path / "u.csv"
    csv_path.write_text(content)
    out = tmp_path / "r.json"
    result = run_cli("verify", spec_path, "--inputs", csv_path, "--point", "c=0", "--steps", 3, "--json", out)
    assert result.exit_code == 2
    assert f"{csv_path}:{where}: error: {message}" in result.output
    assert "Traceback" not in result.output and not out.exists()


@pytest.mark.parametrize("args, message", [
    (["--point", "q=1"], "'q' is not a state"),
    (["--point", "x"], "not of the form NAME=VALUE"),
    (["--point", "x=abc"], "'abc' (for x) is not a number"),
    (["--inputs", "nowhere.csv"], "dubins has no inputs"),
])
def test_bad_options(args, message):
    result = run_cli("verify", DUBINS, *args)
    assert result.exit_code == 2 and message in result.output


def test_missing_initial_law_and_inputs(tmp_path):
    spec_path = tmp_path / "families.yaml"
    spec_path.write_text(FAMILIES)
    result = run_cli("verify", spec_path, "--point", "c=0")
    assert result.exit_code == 2 and "the spec has inputs (u)" in result.output
    csv_path = write_inputs(tmp_path / "u.csv", load_spec(str(spec_path)), 3)
    result = run_cli("verify", spec_path, "--inputs", csv_path)
    assert result.exit_code == 2 and "state 'c' has no initial law" in result.output
    assert "--point c=VALUE" in result.output


# --- the plot ---------------------------------------------------------------------------------------------

def test_plot_is_a_png_with_two_panels_per_output(tmp_path):
    pytest.importorskip("matplotlib")
    from treeringc.tools.plot import figure
    out = tmp_path / "dubins.png"
    result = run_cli("verify", DUBINS, "--steps", 10, "--samples", 2000, "--plot", out)
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = verify.run(load_spec(str(DUBINS)), system_of(DUBINS), Scenario(10), 2000, SEED)
    fig = figure(report)
    assert [v.name for v in report.variables] == ["x", "y"]
    assert len(fig.axes) == 6
    assert [ax.get_title() for ax in fig.axes][:4] == ["E[x] ± 2σ", "Var[x]", "E[y] ± 2σ", "Var[y]"]
    assert fig.axes[4].get_title().startswith("worst |z|")
    assert fig.axes[5].get_title().startswith("significant digits of the covariance")
    assert len(fig.axes[4].get_lines()) == 3 and len(fig.axes[5].get_lines()) == 2


# --- far from the origin ------------------------------------------------------------------------------

def _far_dubins(tmp_path, offset=1e5):
    text = DUBINS.read_text().replace("  x: 0\n", f"  x: {offset}\n").replace("  y: 0\n", f"  y: {offset}\n")
    assert f"x: {offset}" in text
    path = tmp_path / "far.yaml"
    path.write_text(text)
    return path


def test_verify_fails_the_raw_form_far_from_the_origin_and_names_the_central_form(tmp_path):
    path = _far_dubins(tmp_path)
    result = run_cli("verify", path, "--raw", "--steps", 10, "--samples", 2000, "--json", tmp_path / "raw.json")
    assert result.exit_code == verify.EXIT_MISMATCH, result.output
    assert "significant digits" in result.output and "central: true" in result.output
    data = json.loads((tmp_path / "raw.json").read_text())
    assert min(data["raw_significant_digits"]) < verify.MIN_RAW_DIGITS
    assert data["derived"]["names"] == ["Var[x]", "Cov[x,y]", "Var[y]"]
    central = run_cli("verify", path, "--steps", 10, "--samples", 2000, "--central")
    assert central.exit_code == 0, central.output
    assert "the raw form would keep" in central.output


def test_derived_comparisons_pass_at_the_origin_and_digits_are_measured():
    report = verify.run(load_spec(str(DUBINS)), system_of(DUBINS), Scenario(8), 4000, SEED)
    assert report.derived is not None and report.worst_derived[0] < report.threshold
    digits = verify.significant_digits(np.eye(2)[None] * (1 + 1e-7), np.eye(2)[None])
    assert digits[0] == pytest.approx(7.0)


def test_plot_without_matplotlib_says_how_to_get_it(tmp_path, monkeypatch):
    import treeringc.tools.plot
    monkeypatch.setattr(treeringc.tools.plot, "have_matplotlib", lambda: False)
    out = tmp_path / "x.png"
    result = run_cli("verify", DUBINS, "--plot", out)
    assert result.exit_code == 2
    assert "pip install 'treeringc[plot]'" in result.output and not out.exists()


def test_significant_digits_of_deterministic_variables():
    """A point start before any noise reaches it: E[x^2] - E[x]^2 is a rounding residue of 0, not a lost
    digit; one deterministic variable next to a spread one is measured against that spread."""
    residue = np.array([[[2e-17, 0.0], [0.0, -1e-17]]])
    assert verify.significant_digits(residue, np.zeros((1, 2, 2)))[0] == 16.0
    digits = verify.significant_digits(np.diag([1.0, 1e-10])[None], np.diag([1.0, 0.0])[None])
    assert digits[0] == pytest.approx(10.0)
