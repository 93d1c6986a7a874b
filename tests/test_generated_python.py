"""The generated Python module's API: names, shapes, batch axes, initial moments, outputs."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT


@pytest.fixture
def car(compile_python):
    return compile_python(ROOT / "specs" / "unicycle_inputs.yaml")


def test_module_constants(car):
    assert car.STATES == ("x", "y", "v", "cos(theta)", "sin(theta)")
    assert car.INPUTS == ("u_v", "u_theta")
    assert car.MOMENTS[:5] == ("x", "y", "x*y", "x^2", "y^2")
    assert all(car.INDEX[name] == k for k, name in enumerate(car.MOMENTS))


def test_point_start_overrides_laws_and_angles_are_angles(car):
    m = car.initial_moments(x=1.0, y=2.0, v=3.0, theta=0.5)
    assert m[car.INDEX["x*y"]] == pytest.approx(2.0)
    assert m[car.INDEX["cos(theta)"]] == pytest.approx(np.cos(0.5))
    assert m[car.INDEX["y*v*sin(theta)"]] == pytest.approx(6 * np.sin(0.5))
    with pytest.raises(TypeError):
        car.initial_moments(z=1.0)


def test_state_without_law_or_value_is_an_error(compile_python):
    module = compile_python("""
treeringc: 1
name: nolaw
states:
  x: 0.5*x + w
disturbances:
  w: {dist: normal, mean: 0, std: 1}
moments: [x^2]
""")
    with pytest.raises(ValueError, match="'x' has no initial law"):
        module.initial_moments()
    assert module.initial_moments(x=2.0)[module.INDEX["x^2"]] == 4.0


def test_batch_axes_broadcast_and_propagate_shape(car):
    starts = car.initial_moments(x=0.0, y=0.0, v=1.0, theta=np.linspace(0, 1, 7))
    assert starts.shape == (7, len(car.MOMENTS))
    inputs = np.zeros((12, 7, 2))
    inputs[..., 1] = np.linspace(-1, 1, 7)
    trajectory = car.propagate(starts, inputs=inputs)
    assert trajectory.shape == (13, 7, len(car.MOMENTS))
    single = car.propagate(starts[3], inputs=inputs[:, 3])
    np.testing.assert_allclose(trajectory[:, 3], single, rtol=0, atol=0)
    with pytest.raises(ValueError):
        car.step(starts)  # inputs are required


def test_outputs_and_cantelli_bound(car):
    m = car.propagate(car.initial_moments(), inputs=np.ones((10, 2)))[-1]
    mu, sigma = car.mean(m), car.covariance(m)
    assert sigma.shape == (2, 2) and np.allclose(sigma, sigma.T) and np.all(np.linalg.eigvalsh(sigma) > 0)
    a = np.array([1.0, 0.0])
    b = -(mu[0] + 0.5)  # violated when a.p + b > 0: x > mu_x + 0.5
    g_mean, g_var = a @ mu + b, a @ sigma @ a
    assert car.halfspace_risk(m, a, b) == pytest.approx(g_var / (g_var + g_mean**2))
    assert car.halfspace_risk(m, a, -(mu[0] - 0.5)) == 1.0  # x > mu_x - 0.5 holds at the mean
    bounds = car.halfspace_risk(np.stack([m, m]), np.stack([a, -a]), np.array([b, b]))
    assert bounds.shape == (2,)
