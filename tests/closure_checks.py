"""Checks the derived-moment closures (log-normal, gamma: tests/test_closure_lognormal.py,
tests/test_closure_gamma.py) share: Monte Carlo of the closed step, every target equal, JAX gradients against
central differences, on a model of positive states."""
from __future__ import annotations

import numpy as np
import pytest

import c_harness as h
from conftest import import_generated, system_of
from treeringc.tools.simulate import Scenario, sample_paths


def predator_prey(method: str, name: str) -> str:
    """A positive two-state model (gamma starts, gamma noise) closed at order 3 by `method`."""
    return f"""treeringc: 1
name: {name}
central: true
closure: {{method: {method}, order: 3}}
states:
  x: x*(1.1 - 0.1*y)*w
  y: y*(0.9 + 0.1*x)
disturbances:
  w: {{dist: gamma, shape: 400, scale: 0.0025}}
initial:
  x: {{dist: gamma, shape: 100, scale: 0.01}}
  y: {{dist: gamma, shape: 100, scale: 0.01}}
moments: [x, y, x^2, y^2, x*y]
"""


def worst_variance_error(text: str, filename: str, tmp_path, samples: int, steps: int) -> float:
    """The closed step's worst relative error on Var[x] over t = 1..steps against a Monte Carlo of the spec
    (x its first state, the variance its second moment); every mean within 5 standard errors (+1 % of a sd)."""
    from treeringc import load_spec_text
    system = system_of(text)
    module = import_generated(system, tmp_path)
    trajectory = module.propagate(module.initial_moments(), steps=steps)
    spec = load_spec_text(text.encode(), filename)
    worst = 0.0
    for t, state in sample_paths(spec, Scenario(steps), samples, np.random.default_rng(5)):
        if t == 0:
            continue
        mc_mean, mc_variance = state["x"].mean(), state["x"].var(ddof=1)
        worst = max(worst, abs(trajectory[t, 1] / mc_variance - 1))
        assert abs(trajectory[t, 0] - mc_mean) < 5 * np.sqrt(mc_variance / samples) + 0.01 * np.sqrt(mc_variance), t
    return worst


def assert_every_target_agrees(system, tmp_path, steps: int = 20, u=None) -> None:
    """numpy (scalar and batched), JAX, CasADi, C and C++ propagate (and C/C++ step_batch) to the same moments,
    over the input rows `u` (steps x inputs; none by default)."""
    u = np.zeros((steps, 0)) if u is None else np.asarray(u)
    steps = u.shape[0]
    inputs = u if system.inputs else None
    module = import_generated(system, tmp_path)
    m0 = module.initial_moments()
    expected = module.propagate(m0, steps, inputs)
    batched = module.propagate(np.tile(m0, (3, 1)), steps,            # the numpy path (not the scalar one)
                               np.repeat(u[:, None, :], 3, axis=1) if system.inputs else None)
    assert np.allclose(batched[:, 1], expected, rtol=1e-13, atol=1e-16)
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jax_module = import_generated(system, tmp_path, "jax")
    assert np.allclose(np.asarray(jax_module.propagate(m0, steps, inputs)), expected, rtol=1e-12, atol=1e-15)
    pytest.importorskip("casadi")
    casadi_module = import_generated(system, tmp_path, "casadi")
    assert casadi_module.CLOSURE == module.CLOSURE
    assert np.allclose(np.array(casadi_module.propagate(m0, steps, u.T if system.inputs else None)).T, expected,
                       rtol=1e-12, atol=1e-16)
    batch_u = np.array([[2.0], [1.0]])[:, :u.shape[1]]
    problem = h.Problem(np.zeros(len(system.declared_states)), m0, u, np.tile(m0, (2, 1)), batch_u)
    for kind, build in (("cc", h.build_c), ("c++", h.build_cpp)):
        if h.compiler(kind) is None:
            pytest.skip(f"no {kind}")
        out = h.run(build(system, problem, tmp_path / kind.replace("+", "p"), h.compiler(kind)), problem)
        assert np.allclose(out["propagate"], expected, rtol=1e-12, atol=1e-15), kind
        batch = module.step(np.tile(m0, (2, 1)), batch_u if system.inputs else None)   # derived moments too
        assert np.allclose(out["batch"], batch, rtol=1e-12, atol=1e-15), kind
        assert np.allclose(out["batch_inplace"], batch, rtol=1e-12, atol=1e-15), kind


def assert_jax_gradient_matches_differences(system, tmp_path, steps: int = 10, step: float = 1e-7,
                                           rel: float = 1e-5, abs: float = 1e-9) -> np.ndarray:
    """d Var[x](steps) / d m0 through JAX against central differences of the same function; gives the gradient."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jax_module = import_generated(system, tmp_path, "jax")
    m0 = np.asarray(jax_module.initial_moments())

    def final_variance(start):
        return jax_module.propagate(start, steps=steps)[-1, 1]

    gradient = np.asarray(jax.grad(final_variance)(jax.numpy.asarray(m0)))
    for k in range(system.n_moments):
        shifted, lowered = m0.copy(), m0.copy()
        shifted[k] += step
        lowered[k] -= step
        numeric = (float(final_variance(shifted)) - float(final_variance(lowered))) / (2 * step)
        assert gradient[k] == pytest.approx(numeric, rel=rel, abs=abs), k
    return gradient
