"""Naive Monte Carlo of the ORIGINAL (un-lifted) system of a spec, vectorised over samples with numpy.

This is the independent oracle of `treeringc verify`: it never touches the lifted ring, the completion or
the generated code. It samples the spec's initial laws (or fixed `--point` values), draws fresh, mutually
independent disturbances at every step from their laws, and applies the state updates as written in the
spec, evaluated by a small recursive numpy interpreter over the SymPy trees our own parser built.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Dict, Iterator, Mapping, Optional, Tuple

import numpy as np
import sympy

from ..laws.distributions import Law
from ..errors import SpecError
from ..laws.gaussian import JointLaw
from ..frontend.spec import Spec


@dataclass(frozen=True)
class Scenario:
    """What to simulate: a horizon, the input rows (one per step) and fixed initial values."""

    steps: int
    inputs: Optional[np.ndarray] = None                 # shape (steps, len(spec.inputs)), or None
    point: Tuple[Tuple[str, float], ...] = ()           # state name -> fixed initial value
    parameters: Tuple[Tuple[str, float], ...] = ()      # every run-time parameter -> its value

    def input_row(self, spec: Spec, t: int) -> Dict[str, float]:
        if not spec.inputs:
            return {}
        return {name: float(self.inputs[t, i]) for i, name in enumerate(spec.inputs)}


def _float(value) -> float:
    return float(sympy.Float(value, 20))


def sample_law(law: Law, rng: np.random.Generator, size: int) -> np.ndarray:
    """`size` independent draws from `law` (parameters are exact SymPy numbers)."""
    p = dict(law.params)
    family = law.family
    if family == "normal":
        return rng.normal(_float(p["mean"]), np.sqrt(_float(p["var"])), size)
    if family == "uniform":
        return rng.uniform(_float(p["low"]), _float(p["high"]), size)
    if family == "beta":
        return rng.beta(_float(p["alpha"]), _float(p["beta"]), size)
    if family == "gamma":
        return rng.gamma(_float(p["shape"]), _float(p["scale"]), size)
    if family == "exponential":
        return rng.exponential(1.0 / _float(p["rate"]), size)
    if family == "laplace":
        return rng.laplace(_float(p["loc"]), _float(p["scale"]), size)
    if family == "discrete":
        values = np.array([_float(v) for v in p["values"]])
        probs = np.array([_float(q) for q in p["probs"]])
        return values[rng.choice(len(values), size=size, p=probs / probs.sum())]
    if family == "point":
        return np.full(size, _float(p["value"]))
    raise AssertionError(f"unknown family {family}")


def law_mean_variance(law: Law) -> Tuple[float, float]:
    """Mean and variance of `law` in closed form (used by the linearisation)."""
    p = {k: v for k, v in law.params}
    family = law.family
    if family == "normal":
        mean, var = p["mean"], p["var"]
    elif family == "uniform":
        mean, var = (p["low"] + p["high"]) / 2, (p["high"] - p["low"]) ** 2 / 12
    elif family == "beta":
        a, b = p["alpha"], p["beta"]
        mean, var = a / (a + b), a * b / ((a + b) ** 2 * (a + b + 1))
    elif family == "gamma":
        mean, var = p["shape"] * p["scale"], p["shape"] * p["scale"] ** 2
    elif family == "exponential":
        mean, var = 1 / p["rate"], 1 / p["rate"] ** 2
    elif family == "laplace":
        mean, var = p["loc"], 2 * p["scale"] ** 2
    elif family == "discrete":
        mean = sum(q * v for v, q in zip(p["values"], p["probs"]))
        var = sum(q * (v - mean) ** 2 for v, q in zip(p["values"], p["probs"]))
    elif family == "point":
        mean, var = p["value"], 0
    else:
        raise AssertionError(f"unknown family {family}")
    return _float(mean), _float(var)


def evaluate(expr: sympy.Expr, env: Mapping[str, object]):
    """Evaluate a SymPy tree built by `treeringc.frontend.expr` with numpy: numbers, symbols, +, *, ^, its functions.

    No code is generated or evaluated; anything outside that grammar is an internal error.
    """
    if expr.is_Symbol:
        return env[expr.name]
    if expr.is_number:
        return float(expr)
    if expr.is_Add:
        total = evaluate(expr.args[0], env)
        for arg in expr.args[1:]:
            total = total + evaluate(arg, env)
        return total
    if expr.is_Mul:
        product = evaluate(expr.args[0], env)
        for arg in expr.args[1:]:
            product = product * evaluate(arg, env)
        return product
    if expr.is_Pow:
        base = evaluate(expr.base, env)
        if expr.exp.is_Integer:
            return base ** int(expr.exp) if int(expr.exp) >= 0 else 1.0 / base ** (-int(expr.exp))
        return np.power(base, evaluate(expr.exp, env))
    function = _NUMPY_FUNCTIONS.get(type(expr))
    if function is not None:
        values = [evaluate(arg, env) for arg in expr.args]
        if isinstance(expr, (sympy.Min, sympy.Max)):      # SymPy flattens min(min(a, b), c) to Min(a, b, c)
            return functools.reduce(function, values)
        return function(*values)
    raise AssertionError(f"cannot evaluate {type(expr).__name__} node {expr}")


# the expression language's functions (treeringc.frontend.expr: cos, sin, and those of run-time coefficients)
_NUMPY_FUNCTIONS = {
    sympy.cos: np.cos, sympy.sin: np.sin, sympy.tan: np.tan, sympy.atan: np.arctan, sympy.atan2: np.arctan2,
    sympy.exp: np.exp, sympy.log: np.log, sympy.tanh: np.tanh, sympy.Abs: np.abs, sympy.Min: np.minimum,
    sympy.Max: np.maximum,
}


def missing_initial(spec: Spec, point: Mapping[str, float]) -> Tuple[str, ...]:
    return tuple(name for name in spec.state_names if spec.initial_law_of(name) is None and name not in point)


def check_point(spec: Spec, point: Mapping[str, float]) -> None:
    for name in point:
        if name not in spec.state_names:
            raise SpecError(spec.location, f"--point names '{name}', which is not a state",
                            "states: " + ", ".join(spec.state_names))
    for group in spec.initial_groups:
        given = [name for name in group.states if name in point]
        if given and len(given) < len(group.states):
            raise SpecError(spec.location, f"--point gives {', '.join(given)} of the joint initial law "
                            f"'{group.name}'", f"give all of {', '.join(group.states)} or none")
    missing = missing_initial(spec, point)
    if missing:
        raise SpecError(spec.location, f"state '{missing[0]}' has no initial law in the spec",
                        f"give it one under `initial:` or pass --point {missing[0]}=VALUE")


def initial_samples(spec: Spec, point: Mapping[str, float], samples: int,
                    rng: np.random.Generator) -> Dict[str, np.ndarray]:
    """One array of `samples` initial values per declared state (independent across the spec's laws)."""
    check_point(spec, point)
    laws = dict(spec.initial)
    values = {}
    for name in spec.state_names:
        if name in point:
            values[name] = np.full(samples, float(point[name]))
        elif name in laws:
            values[name] = sample_law(laws[name], rng, samples)
    for group in spec.initial_groups:
        if group.states[0] not in point:
            values.update(zip(group.states, sample_joint(group, rng, samples).T))
    return {name: values[name] for name in spec.state_names}


def sample_joint(law: JointLaw, rng: np.random.Generator, size: int) -> np.ndarray:
    """`size` draws (rows) from a joint normal law or mixture of normals, columns in `law.states` order."""
    weights = np.array([float(c.weight) for c in law.components])
    choice = rng.choice(len(weights), size=size, p=weights / weights.sum())
    out = np.empty((size, len(law.states)))
    for k, component in enumerate(law.components):
        rows = choice == k
        mean = np.array([float(v) for v in component.mean])
        cov = np.array([[float(v) for v in row] for row in component.cov])
        out[rows] = rng.multivariate_normal(mean, cov, int(rows.sum()), method="eigh")
    return out


# Euler-Maruyama substeps per step when the spec's SDE is discretised exactly: the oracle integrates the SDE
# itself, with a bias of O(dt / SDE_SUBSTEPS) that is far below the sampling error of verify's sample sizes.
SDE_SUBSTEPS = 100


def sample_paths(spec: Spec, scenario: Scenario, samples: int, rng: np.random.Generator,
                 progress: Optional[Callable[[int], None]] = None) -> Iterator[Tuple[int, Dict[str, np.ndarray]]]:
    """Yield (t, {state: samples at t}) for t = 0..steps; all states update simultaneously from time t."""
    constants = {name: float(value) for name, value in spec.constants}
    state = initial_samples(spec, dict(scenario.point), samples, rng)
    yield 0, state
    if spec.time is not None and spec.time.discretise == "exact":
        yield from _sde_paths(spec, scenario, state, constants, rng, progress)
        return
    for t in range(scenario.steps):
        env = dict(constants)
        env.update(state)
        env.update(scenario.input_row(spec, t))
        for name, law in spec.disturbances:
            env[name] = sample_law(law, rng, samples)
        state = {s.name: np.broadcast_to(evaluate(s.update.expr, env), (samples,)).astype(np.float64)
                 for s in spec.states}
        if progress is not None:
            progress(1)
        yield t + 1, state


def _sde_paths(spec: Spec, scenario: Scenario, state, constants, rng: np.random.Generator, progress,
               substeps: int = SDE_SUBSTEPS):
    """The SDE's own paths: Euler-Maruyama with `substeps` substeps per step, inputs held over each step."""
    samples = len(next(iter(state.values())))
    h = float(spec.time.dt) / substeps
    wiener = [name for name, _ in spec.time.wiener]
    for t in range(scenario.steps):
        for _ in range(substeps):
            env = dict(constants)
            env.update(state)
            env.update(scenario.input_row(spec, t))
            increments = {name: rng.standard_normal(samples) * np.sqrt(h) for name in wiener}
            new = {}
            for s in spec.states:
                value = state[s.name]
                if s.drift is not None:
                    value = value + evaluate(s.drift.expr, env) * h
                for name, located in s.diffusion:
                    value = value + evaluate(located.expr, env) * increments[name]
                new[s.name] = np.broadcast_to(value, (samples,)).astype(np.float64)
            state = new
        if progress is not None:
            progress(1)
        yield t + 1, state
