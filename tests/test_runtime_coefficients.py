"""Run-time coefficients (issue 24): expressions of inputs, parameters and constants wherever a number may
stand (dt*v*kappa and dt*v*tan(delta)/L as angle increments, sqrt(v) as a factor, dt*v as the frequency of
a disturbance inside cos/sin). Checked against independent oracles: the same spec with the inputs' values
written in as constants (folded at 50 digits by the compiler: another path through it), and a Monte Carlo
of the un-lifted model under varying inputs."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from conftest import import_generated, system_of
from montecarlo import Z_LIMIT, lifted, worst_z, worst_z_central
from treeringc.options import Options

DATA = Path(__file__).resolve().parent / "data" / "runtime"
SPECS = sorted(DATA.glob("*.yaml"))
INPUTS = {"bicycle_inputs": {"v": 2.0, "delta": 0.3}, "bicycle_noisy": {"v": 1.5, "delta": -0.2},
          "unicycle_curvature": {"speed": 1.2, "kappa": 0.4}}


def frozen(text: str, values: dict) -> str:
    """The spec with its inputs declared as constants of the given values."""
    text = re.sub(r"^inputs: .*\n", "", text, flags=re.M)
    constants = ", ".join(f"{name}: {value!r}" for name, value in values.items())
    return re.sub(r"^constants: \{", "constants: {" + constants + ", ", text, flags=re.M)


@pytest.mark.parametrize("central", [False, True], ids=["raw", "central"])
@pytest.mark.parametrize("language", ["python", "jax"])
@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.stem)
def test_constant_inputs_equal_the_spec_with_the_inputs_written_in(tmp_path, path, language, central):
    if language == "jax":
        jax = pytest.importorskip("jax")
        jax.config.update("jax_enable_x64", True)
    text = path.read_text()
    values = INPUTS[path.stem]
    options = Options(central=central)
    module = import_generated(system_of(text, options), tmp_path, language)
    reference = import_generated(system_of(frozen(text, values), options), tmp_path, "python")
    assert module.MOMENTS == reference.MOMENTS
    u = np.array([values[name] for name in module.INPUTS])
    steps = 100
    got = np.asarray(module.propagate(module.initial_moments(), steps=steps, inputs=np.tile(u, (steps, 1))))
    want = reference.propagate(reference.initial_moments(), steps=steps)
    scale = np.maximum(np.abs(want).max(axis=0), 1e-300)
    assert np.max(np.abs(got - want) / scale) < 1e-12


def _simulate(path, u_seq, samples, rng):
    """The bicycle/unicycle models as written in tests/data/runtime/, sampled directly (no lifting)."""
    name = path.stem
    n = samples
    x, y, theta = np.zeros(n), np.zeros(n), np.zeros(n)
    if name == "unicycle_curvature":
        theta = rng.normal(0.0, 0.01, n)
    yield 0, lifted({"x": x, "y": y, "theta": theta}, ("theta",))
    for t, u in enumerate(u_seq, start=1):
        if name == "unicycle_curvature":
            speed, kappa = u
            w = rng.normal(0.0, 0.05, n)
            x, y, theta = x + 0.1 * speed * np.cos(theta), y + 0.1 * speed * np.sin(theta), \
                theta + 0.1 * speed * kappa + 0.1 * speed * w
        elif name == "bicycle_inputs":
            v, delta = u
            w = rng.normal(0.0, 0.02, n)
            x, y, theta = x + 0.1 * v * np.cos(theta), y + 0.1 * v * np.sin(theta), \
                theta + 0.1 * v * np.tan(delta) / 2.5 + w
        else:
            v, delta = u
            w, w2 = rng.normal(0.0, 0.02, n), rng.normal(0.0, 0.1, n)
            x, theta = x + 0.1 * v * np.cos(theta) + 0.1 * np.sqrt(v) * w2, theta + 0.1 * v * np.tan(delta) / 2.5 + 0.1 * v * w
        yield t, lifted({"x": x, "y": y, "theta": theta}, ("theta",))


@pytest.mark.parametrize("central", [False, True], ids=["raw", "central"])
@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.stem)
def test_varying_inputs_agree_with_monte_carlo(tmp_path, path, central):
    module = import_generated(system_of(path.read_text(), Options(central=central)), tmp_path)
    rng = np.random.default_rng(7)
    steps = 30
    u_seq = np.column_stack([1.0 + 0.8 * np.sin(0.3 * np.arange(steps)) ** 2, 0.4 * np.cos(0.2 * np.arange(steps))])
    trajectory = module.propagate(module.initial_moments(), steps=steps, inputs=u_seq)
    oracle = worst_z_central if central else worst_z
    z, name, t = oracle(module, trajectory, _simulate(path, u_seq, 200_000, rng))
    assert z < Z_LIMIT, (z, name, t)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")   # numpy warns before the ValueError
def test_a_coefficient_that_is_not_finite_is_an_error_naming_it(tmp_path):
    module = import_generated(system_of((DATA / "bicycle_noisy.yaml").read_text()), tmp_path)
    m0 = module.initial_moments()
    for u in ([-1.0, 0.1], [[1.0, 0.1], [-1.0, 0.1]]):       # sqrt(v) of a negative speed, single and batched
        with pytest.raises(ValueError, match=r"the run-time coefficient sqrt\(v\) is .*not a finite number"):
            module.step(np.broadcast_to(m0, np.shape(u)[:-1] + m0.shape), u)
    with pytest.raises(ValueError, match="not a finite number"):
        module.step(m0, [np.nan, 0.1])
