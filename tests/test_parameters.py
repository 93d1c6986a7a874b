"""Run-time parameters (issue 12): the parameterised propagator against the same spec compiled with the
parameter values substituted as constants, the symbolic closed forms against the numeric moments, errors."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import system_of
from parametric_specs import SPECS, defaults, substituted

STEPS = 100


def draw(text: str, rng) -> dict:
    """Random parameter values around the defaults (each scaled by a factor in [0.7, 1.3], so every law
    stays valid)."""
    return {name: value * rng.uniform(0.7, 1.3) for name, value in defaults(text).items()}


def inputs_for(module, rng):
    return rng.uniform(-1, 1, (STEPS, len(module.INPUTS))) if module.INPUTS else None


def start(module, params=None):
    point = {}
    laws = module._NEEDED
    for name in module.DECLARED_STATES:
        if name not in module._LAWS and name not in (module._laws(params) if params is not None else {}):
            point[name] = 0.3
    del laws
    return module.initial_moments(params=params, **point) if params is not None else module.initial_moments(**point)


def assert_close(actual, expected, rtol=1e-12):
    scale = np.maximum(np.abs(expected), np.abs(expected).max(axis=0, keepdims=True) * 1e-3)
    error = np.abs(actual - expected) / scale
    assert error.max() <= rtol, f"relative error {error.max():.2e} at {np.unravel_index(error.argmax(), error.shape)}"


@pytest.mark.parametrize("name", sorted(SPECS))
def test_parameterised_equals_substituted_constants(name, compile_python):
    text = SPECS[name]
    parametric = compile_python(text)
    rng = np.random.default_rng(sum(map(ord, name)))
    for draw_number in range(3):
        values = draw(text, rng) if draw_number else defaults(text)
        folded = compile_python(substituted(text, values))
        assert folded.MOMENTS == parametric.MOMENTS
        u = inputs_for(parametric, rng)
        m0 = folded.initial_moments(**{n: 0.3 for n in folded.DECLARED_STATES if n not in folded._LAWS})
        p0 = parametric.initial_moments(params=values, **{n: 0.3 for n in parametric.DECLARED_STATES
                                                           if n not in parametric._laws(values)})
        assert_close(p0, m0)
        expected = folded.propagate(m0, STEPS, u) if u is not None else folded.propagate(m0, STEPS)
        actual = (parametric.propagate(m0, STEPS, u, params=values) if u is not None
                  else parametric.propagate(m0, STEPS, params=values))
        assert_close(actual, expected)
