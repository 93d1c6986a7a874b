"""`discretise: exact` in central coordinates: the raw flow composed with the conversions
(treeringc/algebra/central_exact.py), against Van Loan's closed form far from the origin, against the raw exact step at
the origin, against a fine Euler-Maruyama Monte Carlo, in Python, C and C++.
"""
from __future__ import annotations

import numpy as np
import pytest

import c_harness as h
from conftest import ROOT, system_of
from montecarlo import Z_LIMIT, worst_z_central
from test_central import _build
from test_sde import DOUBLE_INTEGRATOR, car, car_paths, sde_spec, van_loan
from treeringc import TreeringcError, build_system, load_spec_text
from treeringc.pipeline import Options

CENTRAL = Options(central=True)
STEPS = 100


def test_double_integrator_far_from_the_origin_is_van_loan(compile_python):
    """Started at p = 5e6 with a millimetre spread: mean and covariance against Van Loan's recursion, which
    the central form tracks to 1e-12 relative (the raw form keeps no digit of the covariance there)."""
    text = DOUBLE_INTEGRATOR + "dependent: [[p, v]]\n"
    module = compile_python(text, CENTRAL)
    assert module.COORDINATES == "central"
    F = np.array([[0.0, 1.0], [0.0, 0.0]])
    G = np.array([[0.0], [0.5]])
    phi, Q = van_loan(F, G, 0.2)
    mean, cov = np.array([5e6, -0.5]), np.array([[1e-6, 2e-7], [2e-7, 1e-6]])
    trajectory = module.propagate(module.initial_moments_gaussian(mean, cov, ["p", "v"]), STEPS)
    index = module.INDEX
    worst = 0.0
    for t in range(STEPS + 1):
        got = np.array([[trajectory[t, index["C[p^2]"]], trajectory[t, index["C[p*v]"]]],
                        [trajectory[t, index["C[p*v]"]], trajectory[t, index["C[v^2]"]]]])
        scale = np.sqrt(np.outer(np.diag(cov), np.diag(cov)))
        worst = max(worst, float(np.max(np.abs(got - cov) / scale)))
        assert abs(trajectory[t, index["mean(p)"]] - mean[0]) <= 1e-15 * abs(mean[0]) * (t + 1)
        mean, cov = phi @ mean, phi @ cov @ phi.T + Q
    assert worst <= 1e-12, f"central covariance off Van Loan by {worst:.3g}"
    raw = compile_python(text)
    start = raw.initial_moments_gaussian(np.array([5e6, -0.5]), np.array([[1e-6, 2e-7], [2e-7, 1e-6]]), ["p", "v"])
    raw_var = raw.propagate(start, STEPS)[-1, raw.MOMENTS.index("p^2")] - raw.propagate(start, STEPS)[-1, 0] ** 2
    assert abs(raw_var - cov[0, 0]) > 1e-3 * cov[0, 0], "the raw form would keep these digits: a weak test"


def _shifted_car(offset: float) -> str:
    return (ROOT / "specs" / "car_sde.yaml").read_text().replace("  x: 0\n  y: 0\n", f"  x: {offset!r}\n  y: {offset!r}\n")


def _relative(actual, expected):
    scale = np.maximum(np.abs(expected), np.abs(expected).max(axis=0, keepdims=True) * 1e-2)
    scale[scale == 0] = 1.0
    return float(np.max(np.abs(actual - expected) / scale))


def _covariance_error(far, origin):
    variance = np.diagonal(origin, axis1=-2, axis2=-1)[1:]
    return float(np.max(np.abs(far - origin)[1:] / np.sqrt(variance[:, :, None] * variance[:, None, :])))


def test_car_sde_at_the_origin_equals_raw_and_far_equals_origin(compile_python):
    raw, central = compile_python(ROOT / "specs" / "car_sde.yaml"), compile_python(_shifted_car(0.0), CENTRAL)
    columns = [central.RAW_MOMENTS.index(n) for n in raw.MOMENTS]
    raw_traj = raw.propagate(raw.initial_moments(), STEPS)
    central_traj = central.propagate(central.initial_moments(), STEPS)
    assert _relative(central.to_raw(central_traj)[:, columns], raw_traj) <= 1e-12
    far = compile_python(_shifted_car(5e6), CENTRAL)
    far_traj = far.propagate(far.initial_moments(), STEPS)
    assert _covariance_error(far.covariance(far_traj), central.covariance(central_traj)) <= 1e-10
    # no coefficient of the step carries the offset: the far trajectory's central moments are the origin's
    c_columns = [k for k, n in enumerate(far.MOMENTS) if n.startswith("C[")]
    np.testing.assert_array_equal(far_traj[:, c_columns], central_traj[:, c_columns])


@pytest.mark.parametrize("language", ["c", "cpp"])
def test_car_sde_central_in_c_and_cpp(language, tmp_path, compile_python):
    trajectories = {}
    for offset in (0.0, 5e6):
        system = system_of(_shifted_car(offset), CENTRAL)
        python = compile_python(_shifted_car(offset), CENTRAL)
        m0 = python.initial_moments()
        u = np.zeros((STEPS, 0))
        problem = h.Problem(np.zeros(len(system.declared_states)), m0, u, python.propagate(m0, 3), u[:3])
        result = h.run(_build(language, system, problem, tmp_path / f"{language}{offset:g}"), problem)
        trajectories[offset] = np.array(result["propagate"])
        assert _relative(trajectories[offset], python.propagate(m0, STEPS)) <= 1e-12
    assert _covariance_error(python.covariance(trajectories[5e6]), python.covariance(trajectories[0.0])) <= 1e-10


def test_by_default_inputs_inside_the_moment_matrix_compile_in_raw_moments_with_a_note(tmp_path):
    """Said by neither spec nor flag, the coordinates are central where available; here they are not, so
    `compile` writes the raw form and says why at the `time:` key; --central makes it the error it was."""
    from click.testing import CliRunner
    from treeringc.cli import main

    text = sde_spec("  x: {drift: u - x, diffusion: {W: 0.5}}\n", "[x, x^2]", extra="inputs: [u]\n")
    assert "central" not in text
    system = build_system(load_spec_text(text.encode(), "sde.yaml"))     # the default: central where available
    assert not system.central and system.exponential is not None
    (note,) = system.compile_notes
    assert "note: compiled in raw moments: central coordinates are not available" in note
    path = tmp_path / "sde.yaml"
    path.write_text(text)
    result = CliRunner().invoke(main, ["compile", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    line = next(line for line in result.output.splitlines() if "note: compiled in raw moments" in line)
    assert line.startswith(f"{path}:") and ", raw, unreduced)" in result.output
    refused = CliRunner().invoke(main, ["compile", str(path), "--central", "-o", str(tmp_path / "c")])
    assert refused.exit_code == 2 and "error: central coordinates are not available" in refused.output
    assert not (tmp_path / "c").exists()
    # where central coordinates are available, the default takes them and says nothing
    first = sde_spec("  x: {drift: u - x, diffusion: {W: 0.5}}\n", "[x]", dt=0.3, extra="inputs: [u]\n")
    default = build_system(load_spec_text(first.encode(), "sde.yaml"))
    assert default.central and not default.compile_notes


def test_inputs_inside_the_moment_matrix_are_refused():
    """An input in the drift, dx = (u - x) dt, multiplies E[x] in d/dt E[x^2]: the raw form then takes the
    exponential at run time, and the central form refuses (treeringc/algebra/central_exact.py says why and what
    would lift it)."""
    text = sde_spec("  x: {drift: u - x, diffusion: {W: 0.5}}\n", "[x, x^2]", extra="inputs: [u]\n")
    with pytest.raises(TreeringcError, match="not available with `discretise: exact` when inputs multiply"):
        system_of(text, CENTRAL)
    assert system_of(text).exponential is not None     # the raw form takes them (run-time exponential)
    # first moments only: no input multiplies a moment, and the central step is exact
    first = sde_spec("  x: {drift: u - x, diffusion: {W: 0.5}}\n", "[x]", dt=0.3, extra="inputs: [u]\n")
    assert system_of(first, CENTRAL).central


def test_monte_carlo_car_far_from_the_origin(compile_python):
    """Every central entry against 1e5 fine Euler-Maruyama paths (dt/1000 substeps), x started at 1e5."""
    text = car(0.2, "exact").replace("x: {dist: normal, mean: 0, std: 0.1}", "x: {dist: normal, mean: 100000, std: 0.1}")
    module = compile_python(text, CENTRAL)
    trajectory = module.propagate(module.initial_moments(), 2)
    paths = car_paths(np.random.default_rng(20261216), 2, 1000, 100_000, 0.2, offset=1e5)
    z, name, t = worst_z_central(module, trajectory, paths)
    assert z < Z_LIMIT, f"{name} at t={t}: z={z:.2f}"
