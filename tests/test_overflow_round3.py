"""Issue 30: numbers that overflow a double at compile time are the spec's error (exit 2, the quantity named,
nothing written) in every target, never a module with a bare `inf` or one that fails at its own defaults."""
import pytest
from click.testing import CliRunner

from treeringc.cli import main

BASE = "treeringc: 1\nname: ovf\n"
CASES = {
    # raw moments: E[x^2] of a start at 1e155 is 1e310 (central coordinates hold 1e155 and 1: no overflow)
    "joint start far out": (BASE + "central: false\nstates:\n  x: x + w\ndisturbances:\n  w: {dist: normal, mean: 0, std: 1}\n"
                            "initial:\n  pose: {dist: mvnormal, of: [x], mean: [1e155], cov: [[1]]}\n"
                            "moments: [x, x^2, x^3, x^4]\n", "ovf.yaml:9:9: error: the initial moment x^2 under the "
                            "spec's initial laws is inf"),
    "exact step too long": (BASE + "time: {continuous: true, dt: 100, discretise: exact}\nwiener: [W]\nstates:\n"
                            "  x: {drift: 5*x, diffusion: {W: 1}}\ninitial: {x: 0}\nmoments: [x, x^2]\ncentral: false\n",
                            "ovf.yaml:3:7: error: a coefficient of the update of x^2 is inf"),
    "exact step too long, central": (BASE + "time: {continuous: true, dt: 100, discretise: exact}\nwiener: [W]\n"
                                     "states:\n  x: {drift: 5*x, diffusion: {W: 1}}\ninitial: {x: 0}\n"
                                     "moments: [x, x^2]\n",
                                     "ovf.yaml:3:7: error: a coefficient of the update of C[x^2] is inf"),
    "default divides by zero": (BASE + "parameters: {tau: 0}\nstates:\n  x: x + x/tau + w\n"
                                "disturbances:\n  w: {dist: normal, mean: 0, std: 1}\ninitial: {x: 0}\nmoments: [x]\n",
                                "ovf.yaml:3:14: error: at the parameters' defaults (tau = 0) the run-time coefficient "
                                "1 + 1/tau is not a number"),
    "default squared overflows": (BASE + "parameters: {a: 1e200}\nstates:\n  x: x + a*a*w\n"
                                  "disturbances:\n  w: {dist: normal, mean: 0, std: 1}\ninitial: {x: 0}\n"
                                  "moments: [x, x^2]\n", "ovf.yaml:3:14: error: at the parameters' defaults "
                                  "(a = 1e+200) the run-time coefficient a^4 is 1.0e+800"),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("language", ["python", "jax", "c", "cpp"])
def test_an_overflow_at_compile_time_is_the_specs_error(tmp_path, monkeypatch, case, language):
    text, expected = CASES[case]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ovf.yaml").write_text(text)
    result = CliRunner().invoke(main, ["compile", "ovf.yaml", "--lang", language, "-o", "out"])
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(expected), result.stderr
    assert not (tmp_path / "out").exists()
