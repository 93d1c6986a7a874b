"""The generated Python module steps one trajectory on Python floats (`_step_one`) and batches with numpy:
the two agree bit for bit (or within 1e-15 relative, the issue's bound, should a platform's cos differ
between math and numpy) on every spec in the repository, and one trajectory falls back to numpy where
Python floats raise (overflow, cos(inf))."""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from conftest import import_generated, system_of

ROOT = Path(__file__).resolve().parent.parent
# Issue 17's stress specs (bench/specs/stress_*.yaml) are included: their powers of input atoms showed that
# Python's float ** rounds differently from numpy's power (1.2e-13 apart after 40 steps until the fast path
# took its powers from numpy).
SPECS = (sorted((ROOT / "specs").glob("*.yaml")) + sorted((ROOT / "tests" / "data").glob("*.yaml"))
         + sorted((ROOT / "bench" / "specs").glob("*.yaml")))


def agree(single, batched):
    single, batched = np.asarray(single), np.asarray(batched)
    assert single.shape == batched.shape
    same = (single == batched) | (np.isnan(single) & np.isnan(batched))
    close = np.abs(single - batched) <= 1e-15 * np.abs(batched)
    assert np.all(same | close), np.max(np.abs(single - batched) / np.abs(batched))


def start(module, rng):
    """Moments of a point start far from the origin (angles anywhere), so that every moment is non-zero."""
    point = {name: rng.uniform(-50.0, 50.0) for name in module.DECLARED_STATES}
    return module.initial_moments(**point)


@pytest.fixture(params=SPECS, ids=lambda p: p.stem, scope="module")
def module(request, tmp_path_factory):
    return import_generated(system_of(request.param), tmp_path_factory.mktemp(request.param.stem))


def test_one_trajectory_matches_the_batched_path(module):
    rng = np.random.default_rng(17)
    n_inputs, steps = len(module.INPUTS), 40
    m = start(module, rng)
    inputs = rng.normal(size=(steps, n_inputs)) * 3.0 if n_inputs else None
    u = inputs[0] if n_inputs else None
    agree(module.step(m, u), module.step(m[None, :], None if u is None else u[None, :])[0])
    single = module.propagate(m, steps, inputs)
    batched = module.propagate(m[None, :], steps, None if inputs is None else inputs[:, None, :])[:, 0]
    assert single.shape == (steps + 1, len(module.MOMENTS)) and single.dtype == np.float64
    agree(single, batched)
    assert module.propagate(m, 0, inputs[:0] if n_inputs else None).shape == (1, len(module.MOMENTS))


def test_a_vector_with_a_batch_of_inputs_is_still_a_batch(tmp_path):
    module = import_generated(system_of(ROOT / "specs" / "unicycle_inputs.yaml"), tmp_path)
    rng = np.random.default_rng(1)
    m = start(module, rng)
    u = rng.normal(size=(5, len(module.INPUTS)))
    out = module.step(m, u)
    assert out.shape == (5, len(module.MOMENTS))
    for k in range(5):
        agree(module.step(m, u[k]), out[k])


@pytest.mark.parametrize("value", [1e200, np.inf, np.nan])
def test_where_python_floats_raise_numpy_decides(tmp_path, value):
    module = import_generated(system_of(ROOT / "specs" / "unicycle_inputs.yaml"), tmp_path)
    m = start(module, np.random.default_rng(2))
    u = np.full(len(module.INPUTS), value)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        agree(module.step(m, u), module.step(m[None, :], u[None, :])[0])
        agree(module.propagate(m, 3, np.tile(u, (3, 1))), module.propagate(m[None, :], 3, np.tile(u, (3, 1, 1)))[:, 0])
