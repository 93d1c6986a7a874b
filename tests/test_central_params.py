"""Run-time parameters in central coordinates, in Python, C and C++.

At the origin the central form with parameters at non-default values, converted by to_raw, equals the raw
parameterised form (itself checked against the spec with the values substituted as constants, in
tests/test_parameters.py) and the central form of the substituted spec (every number folded at compile
time). Far from the origin its covariance equals the origin-started one. Monte Carlo with hand-written
simulators checks every central entry at non-default parameter values. Parametric initial laws give their
central moments in closed forms without subtraction.
"""
from __future__ import annotations

import numpy as np
import pytest

from conftest import system_of
from montecarlo import Z_LIMIT, worst_z_central
from parametric_specs import SPECS, defaults, substituted
from test_parameters import assert_close
from test_parameters_c import _compile, _floats, _run
from test_parameters_mc import FAMILY_PARAMS, simulate_car, simulate_families
from treeringc import TreeringcError
from treeringc.pipeline import Options

CENTRAL = Options(central=True)
STEPS = 100


def central_variant(text: str) -> str:
    """The spec with a uniform angle's initial width as a number: in central coordinates only a normal angle
    law may have a parametric spread (test_angle_spread_parameter_is_refused)."""
    return text.replace("theta: {dist: uniform, low: -h, high: h}", "theta: {dist: uniform, low: -0.4, high: 0.4}")


TEXTS = {name: central_variant(text) for name, text in SPECS.items()}


def values_for(text: str, seed: int) -> dict:
    """Non-default parameter values (each default scaled by a factor in [0.7, 1.3]: every law stays valid)."""
    rng = np.random.default_rng(seed)
    return {name: value * rng.uniform(0.7, 1.3) for name, value in defaults(text).items()}


def _points(text: str) -> dict:
    return {s.name: 0.3 for s in system_of(text).initial_states if s.law is None and s.needed}


def _run_python(module, m0, u, values):
    return (module.propagate(m0, STEPS, u, params=values) if u is not None
            else module.propagate(m0, STEPS, params=values))


@pytest.mark.parametrize("name", sorted(TEXTS))
def test_origin_central_equals_raw_and_substituted(name, compile_python):
    text = TEXTS[name]
    raw, central = compile_python(text), compile_python(text, CENTRAL)
    assert central.COORDINATES == "central" and central.PARAMETERS == raw.PARAMETERS
    values = values_for(text, sum(map(ord, name)))
    point = _points(text)
    u = np.random.default_rng(1).uniform(-1, 1, (STEPS, len(raw.INPUTS))) if raw.INPUTS else None
    raw_traj = _run_python(raw, raw.initial_moments(params=values, **point), u, values)
    central_traj = _run_python(central, central.initial_moments(params=values, **point), u, values)
    columns = [central.RAW_MOMENTS.index(n) for n in raw.MOMENTS]
    assert_close(central.to_raw(central_traj)[:, columns], raw_traj)
    # the same values folded at compile time, in central coordinates: initial state and trajectory
    folded = compile_python(substituted(text, values), CENTRAL)
    assert folded.MOMENTS == central.MOMENTS
    m0 = folded.initial_moments(**point)
    np.testing.assert_allclose(central.initial_moments(params=values, **point), m0, rtol=1e-12, atol=0)
    expected = folded.propagate(m0, STEPS, u) if u is not None else folded.propagate(m0, STEPS)
    assert_close(central_traj, expected)


CAR_FAR = TEXTS["car"].replace("moments: [x, y, x^2, y^2, x*y]",
                                "moments: [x, y, x^2, y^2, x*y]\noutputs: {mean: [x, y], covariance: [x, y]}")


def car_at(offset: float, noise) -> str:
    start = (f"  x: {{dist: normal, mean: {offset!r}, std: {noise!r}}}\n  y: {{dist: normal, mean: {offset!r}, "
             f"std: {noise!r}}}\n" if noise else f"  x: {offset!r}\n  y: {offset!r}\n")
    return CAR_FAR.replace("  x: 0\n  y: 0\n", start)


PARAMS = {"dt": 0.2, "sigma_th": 0.3, "sigma_v": 0.1, "v_max": 1.5, "phi": -0.2}
FAR = ((5e6, None), (1e5, 1e-3))


def _covariance_error(far, origin, module):
    names = [f"C[{a}*{b}]" if a != b else f"C[{a}^2]" for a, b in (("x", "x"), ("y", "y"), ("x", "y"))]
    columns = [module.INDEX[n] for n in names]
    scale = np.sqrt(origin[1:, [module.INDEX["C[x^2]"]]] * origin[1:, [module.INDEX["C[y^2]"]]])
    assert np.all(scale > 0) and np.array_equal(far[0, columns], origin[0, columns])
    return float(np.max(np.abs(far[1:, columns] - origin[1:, columns]) / scale))


@pytest.mark.parametrize("offset, noise", FAR, ids=["5e6", "1e5-1mm"])
def test_far_from_origin_with_parameters_python(offset, noise, compile_python):
    origin, far = compile_python(car_at(0.0, noise), CENTRAL), compile_python(car_at(offset, noise), CENTRAL)
    u = np.column_stack([np.sin(0.3 * np.arange(STEPS))])
    at_origin = origin.propagate(origin.initial_moments(params=PARAMS), STEPS, u, params=PARAMS)
    far_away = far.propagate(far.initial_moments(params=PARAMS), STEPS, u, params=PARAMS)
    error = _covariance_error(far_away, at_origin, far)
    assert error <= 1e-10, f"the covariance far from the origin is off by {error:.3g} (relative)"
    np.testing.assert_allclose(far.covariance(far_away), origin.covariance(at_origin), rtol=1e-10, atol=0)
    # the parameters matter: the defaults give another covariance
    default = far.propagate(far.initial_moments(), STEPS, u)
    assert _covariance_error(default, at_origin, far) > 1e-2


@pytest.mark.parametrize("language", ["c", "cpp"])
def test_c_and_cpp_central_with_parameters(language, tmp_path, compile_python):
    """C and C++ against the Python central module at non-default values (1e-12), and far from the origin
    against the origin start (1e-10)."""
    u = np.column_stack([np.sin(0.3 * np.arange(STEPS))])
    trajectories = {}
    for offset in (0.0, 5e6):
        text = car_at(offset, None)
        system = system_of(text, CENTRAL)
        python = compile_python(text, CENTRAL)
        binary = _compile(tmp_path / f"at{offset:g}", system, language) \
            if (tmp_path / f"at{offset:g}").mkdir() is None else None
        m0 = python.initial_moments(params=PARAMS)
        rows = _run(binary, [PARAMS[p.name] for p in system.parameters], m0, u)
        assert rows["code"][0] == ["0"]
        native = _floats(rows, "propagate")
        assert_close(native, python.propagate(m0, STEPS, u, params=PARAMS))
        trajectories[offset] = native
    assert _covariance_error(trajectories[5e6], trajectories[0.0], python) <= 1e-10


def test_monte_carlo_car_with_parameters_far_from_origin(compile_python):
    """Every central entry against a hand-written simulator, at non-default parameter values, at 1e5 with a
    millimetre position spread."""
    module = compile_python(car_at(1e5, 1e-3), CENTRAL)
    steps, n = 15, 40_000
    u = np.column_stack([np.sin(np.arange(steps))])
    trajectory = module.propagate(module.initial_moments(params=PARAMS), steps, u, params=PARAMS)
    rng = np.random.default_rng(21)
    paths = simulate_car(PARAMS, rng, u, rng.normal(1e5, 1e-3, n), rng.normal(1e5, 1e-3, n),
                         rng.normal(0.1, PARAMS["sigma_th"], n))
    z, name, t = worst_z_central(module, trajectory, paths)
    assert z < Z_LIMIT, f"{name} at step {t} is off by {z:.1f} standard errors"


def test_monte_carlo_every_family_with_parameters(compile_python):
    module = compile_python(TEXTS["families"], CENTRAL)
    trajectory = module.propagate(module.initial_moments(params=FAMILY_PARAMS), 15, params=FAMILY_PARAMS)
    z, name, t = worst_z_central(module, trajectory, simulate_families(FAMILY_PARAMS, np.random.default_rng(22), 15))
    assert z < Z_LIMIT, f"{name} at step {t} is off by {z:.1f} standard errors"


LAWS = """
treeringc: 1
name: plaws
central: true
parameters:
  m: 5000000.0
  s: 0.001
  lo: 4999999.5
  hi: 5000000.25
  k: 2.5
  th: 0.3
  loc: 100000.0
  bl: 0.002
  phase: 0.7
  spread: 0.01
states: {a: a, b: b, c: c, d: d, theta: theta, phi: phi, z: z + cos(theta) + sin(phi)}
initial:
  a: {dist: normal, mean: m, std: s}
  b: {dist: uniform, low: lo, high: hi}
  c: {dist: gamma, shape: k, scale: th}
  d: {dist: laplace, loc: loc, scale: bl}
  theta: {dist: normal, mean: phase, std: 0.1}
  phi: {dist: normal, mean: phase, std: spread}
moments: [{order: 4, of: [a]}, {order: 4, of: [b]}, {order: 4, of: [c]}, {order: 4, of: [d]},
          "cos(theta)^3", "cos(theta)*sin(theta)^2", "cos(phi)^4", "cos(phi)^2*sin(phi)^2", "sin(phi)^4"]
"""


def test_parametric_initial_laws_give_central_moments_without_subtraction(compile_python):
    """Far from the origin with a millimetre spread the run-time closed forms keep every digit: against the
    spec with the values as numbers (central moments folded at 50 digits at compile time)."""
    module = compile_python(LAWS)
    values = {"m": 4e6, "s": 0.003, "lo": 3999999.25, "hi": 4000000.5, "k": 3.5, "th": 0.2, "loc": -2e5,
              "bl": 0.004, "phase": -1.1, "spread": 1e-4}
    folded = compile_python(substituted(LAWS, values))
    actual, expected = module.initial_moments(params=values, z=0.0), folded.initial_moments(z=0.0)
    np.testing.assert_allclose(actual, expected, rtol=1e-13, atol=0)
    assert actual[module.INDEX["C[a^2]"]] == pytest.approx(0.003 ** 2, rel=1e-15)
    assert actual[module.INDEX["C[b^2]"]] == pytest.approx(1.25 ** 2 / 12, rel=1e-15)
    assert actual[module.INDEX["C[c^2]"]] == pytest.approx(3.5 * 0.2 ** 2, rel=1e-15)   # k theta^2
    assert module.INDEX["C[cos(phi)^2*sin(phi)^2]"] and module.INDEX["C[cos(theta)^3]"]
    batch = module.initial_moments(params=dict(values, s=np.array([0.001, 0.002])), z=0.0)
    assert batch.shape == (2, len(module.MOMENTS))
    assert batch[1, module.INDEX["C[a^2]"]] == pytest.approx(4e-6, rel=1e-15)


def test_angle_spread_parameter_is_refused():
    with pytest.raises(TreeringcError, match="uniform initial law of angle 'theta' depends on parameters in its"):
        system_of(SPECS["trig"], CENTRAL)


def test_verify_central_with_parameters(tmp_path):
    from click.testing import CliRunner
    from treeringc.cli import main
    spec = tmp_path / "pcar.yaml"
    spec.write_text(car_at(1e5, 1e-3).replace("inputs: [u_theta]\n", "inputs: [u_theta]\ncentral: true\n"))
    inputs = tmp_path / "u.csv"
    inputs.write_text("u_theta\n" + "0.1\n" * 10)
    result = CliRunner().invoke(main, ["verify", str(spec), "--steps", "10", "--samples", "4000", "--inputs",
                                       str(inputs), "--param", "sigma_th=0.3", "--param", "dt=0.2"])
    assert result.exit_code == 0, result.output
    assert "PASS" in result.output
