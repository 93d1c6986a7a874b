"""The fast TreeRing (integer power memo, raw mpmath folding) against oracles that share none of its code.

1. A brute-force TreeRing for the paper's Dubins car written here over plain SymPy expressions: expand
   prod f_i^alpha_i, take the expectation of the disturbance part with moments derived in this file (Beta
   moments as a product of ratios, normal trigonometric moments through e^{ikw}), split the state part by
   the car's independence structure written out by hand, and repeat until closed. Its basis and every
   coefficient must equal the compiler's, at order 3 in both forms.
2. Monte Carlo: fourth-order moments of the order-4 car, propagated by the generated module, agree with
   simulated trajectories (z-scores).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy

from conftest import system_of

ROOT = Path(__file__).resolve().parent.parent
CAR = (ROOT / "specs" / "dubins.yaml").read_text()


def car_text(order: int, form: str = "reduced") -> str:
    lines = [line for line in CAR.splitlines() if not line.startswith("moments:")]
    lines.append(f"moments: [{{order: {order}, of: [x, y]}}]")
    lines.append(f"form: {form}")
    return "\n".join(lines) + "\n"


# --- an independent TreeRing over SymPy expressions ----------------------------------------------------
X, Y, V, C, S = STATE = sympy.symbols("x y v c s")
WV, CW, SW = sympy.symbols("wv cw sw")           # w_v, cos(w_theta), sin(w_theta)
UPDATES = (X + V * C, Y + V * S, V + WV, C * CW - S * SW, S * CW + C * SW)
BETA_A, BETA_B = sympy.Integer(10), sympy.Integer(1000)
MU, VAR = sympy.Rational(4, 100), sympy.Rational(3, 100)
DIGITS = 40


def beta_moment(k: int):
    """E[w^k] for w ~ Beta(a, b): prod_{r<k} (a + r) / (a + b + r)."""
    return sympy.prod([(BETA_A + r) / (BETA_A + BETA_B + r) for r in range(k)])


def trig_moment(m: int, n: int):
    """E[cos(w)^m sin(w)^n] for w ~ N(mu, var), from E[e^{ikw}] = e^{ik mu - k^2 var / 2}."""
    z = sympy.Symbol("z")
    poly = sympy.Poly(sympy.expand(((z + 1 / z) / 2) ** m * ((z - 1 / z) / (2 * sympy.I)) ** n * z ** (m + n)), z)
    total = 0
    for (power,), coefficient in poly.terms():
        k = power - (m + n)
        total += coefficient * sympy.exp(sympy.I * k * MU - k * k * VAR / 2)
    return sympy.re(sympy.expand_complex(total))


def car_factors(exponents, form: str):
    """v is independent of (cos, sin) of theta; x and y depend on both."""
    if not any(exponents):
        return ()
    a, b, k, m, n = exponents
    if form == "reduced" and a == b == 0 and k and (m or n):
        return ((0, 0, k, 0, 0), (0, 0, 0, m, n))
    return (tuple(exponents),)


def reference_completion(requests, form: str):
    """{moment exponents: {sorted factor tuple: coefficient}} by breadth-first closure."""
    basis, queue, updates = set(requests), list(requests), {}
    moments = {}
    while queue:
        alpha = queue.pop(0)
        expanded = sympy.Poly(sympy.expand(sympy.prod([f ** e for f, e in zip(UPDATES, alpha)])),
                              *STATE, WV, CW, SW)
        update = {}
        for monomial, coefficient in expanded.terms():
            state, (kv, mc, ns) = monomial[:5], monomial[5:]
            key = (kv, mc, ns)
            if key not in moments:
                moments[key] = sympy.N(beta_moment(kv) * trig_moment(mc, ns), DIGITS)
            factors = tuple(sorted(car_factors(state, form)))
            update[factors] = update.get(factors, 0) + coefficient * moments[key]
        kept = {f: float(c) for f, c in update.items() if abs(c) > sympy.Float(10) ** (10 - DIGITS)}
        updates[alpha] = kept
        for factors in kept:
            for factor in factors:
                if factor not in basis:
                    basis.add(factor)
                    queue.append(factor)
    return updates


@pytest.mark.parametrize("form", ["reduced", "unreduced"])
def test_order3_car_matches_bruteforce_treering(form):
    system = system_of(car_text(3, form))
    assert system.states == ("x", "y", "v", "cos(theta)", "sin(theta)")
    requests = [e for e in system.exponents if sum(e[2:]) == 0]  # the requested x, y moments
    reference = reference_completion(requests, form)
    assert set(system.exponents) == set(reference)
    for exponents, terms in zip(system.exponents, system.updates):
        assert all(not any(t.input_powers) for t in terms)
        ours = {tuple(sorted(system.exponents[i] for i in t.factors)): t.coefficient for t in terms}
        expected = reference[exponents]
        assert set(ours) == set(expected), exponents
        for factors, value in expected.items():
            assert ours[factors] == pytest.approx(value, rel=1e-13, abs=1e-300), (exponents, factors)


# --- Monte Carlo at order 4 -------------------------------------------------------------------------------
def test_order4_car_fourth_moments_agree_with_monte_carlo(compile_python):
    module = compile_python(car_text(4))
    steps, samples = 15, 40_000
    trajectory = module.propagate(module.initial_moments(), steps)
    system = system_of(car_text(4))
    index = {e: i for i, e in enumerate(system.exponents)}

    rng = np.random.default_rng(20261213)
    x = np.zeros(samples)
    y = np.zeros(samples)
    v = np.ones(samples)
    theta = rng.normal(0.0, 0.01, samples)
    for _ in range(steps):
        x, y = x + v * np.cos(theta), y + v * np.sin(theta)
        v = v + rng.beta(10, 1000, samples)
        theta = theta + rng.normal(0.04, np.sqrt(0.03), samples)
    checked = 0
    for a, b in [(4, 0), (3, 1), (2, 2), (1, 3), (0, 4), (2, 0), (1, 1), (0, 2)]:
        sample = x ** a * y ** b
        exact = trajectory[steps, index[(a, b, 0, 0, 0)]]
        z = (sample.mean() - exact) / (sample.std(ddof=1) / np.sqrt(samples))
        assert abs(z) < 5.0, (a, b, exact, sample.mean(), z)
        checked += 1
    assert checked == 8


def test_cached_double_factorial_is_mpmath_fac2_bit_for_bit():
    import mpmath

    from treeringc.laws.distributions import WORKING_DIGITS, _double_factorial

    with mpmath.workdps(WORKING_DIGITS):
        for n in range(-1, 260, 2):
            assert _double_factorial(n)._mpf_ == mpmath.fac2(n)._mpf_, n


CANCEL = """\
treeringc: 1
name: cancel
states:
  x: 0.5*x + (w1 - w2)*y + w1*w2*x
  y: 0.9*y + w1 - w2 + 0.1*cos(theta)
  theta: theta + w1 - w2
disturbances:
  w1: {dist: normal, mean: 0.3, var: 0.01}
  w2: {dist: uniform, low: 0.1, high: 0.5}
initial:
  x: 0
  y: 0
  theta: 0
moments: [x, y, x*y]
"""


def test_terms_that_cancel_between_disturbances_are_dropped():
    """E[w1] = E[w2] = 0.3 (one from a normal law, one from a uniform law, so the two 50-digit values are
    computed differently): every term carrying E[w1] - E[w2] must vanish, and only those."""
    system = system_of(CANCEL)
    updates = {system.moments[k]: {tuple(system.moments[i] for i in t.factors): t.coefficient for t in terms}
               for k, terms in enumerate(system.updates)}
    assert updates["x"] == {("x",): pytest.approx(0.5 + 0.3 * 0.3, rel=1e-15)}
    assert updates["y"] == {("y",): pytest.approx(0.9, rel=1e-15), ("cos(theta)",): pytest.approx(0.1, rel=1e-15)}
    # In E[x*y]', 0.9 (w1 - w2) y^2 cancels while (w1 - w2)^2 y stays: E[(w1 - w2)^2] = 0.01 + 0.4^2 / 12
    xy = updates["x*y"]
    assert ("y^2",) not in xy
    assert xy[("y",)] == pytest.approx(0.01 + 0.16 / 12, rel=1e-13)
    assert xy[("x*y",)] == pytest.approx(0.9 * (0.5 + 0.3 * 0.3), rel=1e-13)
