"""A linear Gaussian system: the generated mean and covariance equal the Kalman prediction recursion."""
from __future__ import annotations

import numpy as np

from conftest import ROOT

DT = 0.1
A = np.array([[1.0, DT], [0.0, 0.98]])
B = np.array([0.5 * DT**2, DT])
NOISE_MEAN = np.array([0.0, 0.01])
NOISE_COV = np.diag([1e-4, 0.05**2])


def kalman(mu, P, inputs):
    means, covs = [mu], [P]
    for u in inputs:
        mu = A @ mu + B * u + NOISE_MEAN
        P = A @ P @ A.T + NOISE_COV
        means.append(mu)
        covs.append(P)
    return np.array(means), np.array(covs)


def test_spec_initial_laws_follow_kalman(compile_python):
    module = compile_python(ROOT / "specs" / "linear_gaussian.yaml")
    inputs = np.sin(np.arange(60) / 5.0)[:, None]
    trajectory = module.propagate(module.initial_moments(), inputs=inputs)
    means, covs = kalman(np.array([0.0, 2.0]), np.diag([1.0, 0.25]), inputs[:, 0])
    np.testing.assert_allclose(module.mean(trajectory), means, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(module.covariance(trajectory), covs, rtol=1e-9, atol=1e-12)


def test_correlated_start_of_a_dependent_group(compile_python):
    """pos and vel are declared dependent, so E[pos*vel] is a moment of its own and may start correlated."""
    module = compile_python(ROOT / "specs" / "linear_gaussian.yaml")
    mu0 = np.array([1.0, -0.5])
    P0 = np.array([[0.4, 0.15], [0.15, 0.2]])
    m0 = np.zeros(len(module.MOMENTS))
    second = P0 + np.outer(mu0, mu0)
    m0[module.INDEX["pos"]], m0[module.INDEX["vel"]] = mu0
    m0[module.INDEX["pos^2"]] = second[0, 0]
    m0[module.INDEX["pos*vel"]] = second[0, 1]
    m0[module.INDEX["vel^2"]] = second[1, 1]
    inputs = np.cos(np.arange(40) / 3.0)[:, None]
    trajectory = module.propagate(m0, inputs=inputs)
    means, covs = kalman(mu0, P0, inputs[:, 0])
    np.testing.assert_allclose(module.mean(trajectory), means, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(module.covariance(trajectory), covs, rtol=1e-9, atol=1e-12)
