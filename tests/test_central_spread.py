"""Central coordinates take a disturbance's central moments from its spread (issue 30).

A disturbance enters the central form as E[w] + (w - E[w]) (treeringc.algebra.central), so what a step adds to
the central moments is the law's central moments, computed from its spread: a closed form in the spread
parameters for a parametric law, the exact value for a law of numbers. Each family is put far from 0 with a tiny
spread, where any difference of raw moments (E[w^2] - E[w]^2) would keep no digit, and one step of
`v: 0.5*v + c*w` is compared with mpmath at 60 digits: mean(v) = c E[w], C[v^k] = c^k E[(w - E w)^k], in Python,
C, C++ and JAX. Also: a discrete law with parametric probabilities inside cos (it crashed), and a parametric
gamma inside cos at large shapes (1 - i s)^-k keeps its digits.
"""
from __future__ import annotations

import mpmath
import numpy as np
import pytest

from conftest import import_generated, system_of
from test_parameters_c import _compile, _floats, _run
from treeringc.pipeline import Options

CENTRAL = Options(central=True)
mp = mpmath.mpf


def _moments(samples):
    """mean and E[(w - E w)^k], k = 2, 3, 4, of a finite law given as (value, probability) pairs at 60 digits."""
    mean = mpmath.fsum(p * v for v, p in samples)
    return mean, [mpmath.fsum(p * (v - mean) ** k for v, p in samples) for k in (2, 3, 4)]


def _oracle(family, values, constants=()):
    """mean and central moments 2..4 of the law, from closed forms in mpmath (60 digits): a parameter is the
    double the code is given, a constant of the spec (named in `constants`) its exact decimal."""
    with mpmath.workdps(60):
        v = {k: mp(str(x)) if k in constants else mp(float(x)) for k, x in values.items()}
        if family == "normal":
            s2 = v["b"] ** 2
            return v["mu"], [s2, mp(0), 3 * s2 ** 2]
        if family == "uniform":
            h = (v["hi"] - v["lo"]) / 2
            return (v["hi"] + v["lo"]) / 2, [h ** 2 / 3, mp(0), h ** 4 / 5]
        if family == "laplace":
            b = v["b"]
            return v["mu"], [2 * b ** 2, mp(0), 24 * b ** 4]
        if family == "gamma":
            k, t = v["k"], v["th"]
            return k * t, [k * t ** 2, 2 * k * t ** 3, 3 * k * (k + 2) * t ** 4]
        if family == "exponential":
            r = v["r"]
            return 1 / r, [1 / r ** 2, 2 / r ** 3, 9 / r ** 4]
        if family == "beta":     # raw moments (alpha)_k / (alpha + beta)_k at 120 digits, then centred
            with mpmath.workdps(120):
                a, b = v["al"], v["be"]
                raw = [mpmath.rf(a, j) / mpmath.rf(a + b, j) for j in range(5)]
                mean = raw[1]
                central = [mpmath.fsum(mpmath.binomial(k, j) * raw[j] * (-mean) ** (k - j) for j in range(k + 1))
                           for k in (2, 3, 4)]
            return +mean, [+c for c in central]
        if family == "discrete":
            return _moments([(v["v1"], v["p"]), (v["v2"], 1 - v["p"])])
    raise AssertionError(family)


# (family, law text, parameter values): far from 0, tiny spreads
PARAMETRIC = [
    ("normal", "{dist: normal, mean: 0.27, std: b}", {"mu": 0.27, "b": 1e-7}),
    ("normal", "{dist: normal, mean: mu, std: b}", {"mu": 1e4, "b": 1e-9}),
    ("uniform", "{dist: uniform, low: lo, high: hi}", {"lo": 9999.999, "hi": 10000.001}),
    ("laplace", "{dist: laplace, loc: 0.27, scale: b}", {"mu": 0.27, "b": 1e-7}),
    ("laplace", "{dist: laplace, loc: mu, scale: b}", {"mu": 1e4, "b": 1e-6}),
    ("gamma", "{dist: gamma, shape: k, scale: th}", {"k": 1e8, "th": 1e-4}),
    ("exponential", "{dist: exponential, rate: r}", {"r": 1e-4}),
    ("beta", "{dist: beta, alpha: al, beta: be}", {"al": 1e6, "be": 3e6}),
    ("discrete", "{dist: discrete, values: [9999.999, 10000.001], probs: [p, 1 - p]}",
     {"v1": 9999.999, "v2": 10000.001, "p": 0.3}),
    ("discrete", "{dist: discrete, values: [v1, v2], probs: [p, 1 - p]}",
     {"v1": 9999.999, "v2": 10000.001, "p": 0.3}),
]


def _spec(law: str, parameters: dict = None) -> str:
    """One step of v: 0.5*v + c*w adds c^k E[(w - E w)^k] to C[v^k]; c is a parameter unless `parameters` is
    None (then the spec has none, and c = 1.5 is folded)."""
    if parameters is None:
        head, gain = "", "1.5"
    else:
        params = "".join(f"  {name}: {value!r}\n" for name, value in parameters.items())
        head, gain = f"parameters:\n  c: 1.5\n{params}", "c"
    return (f"treeringc: 1\nname: spread\n{head}states:\n  v: 0.5*v + {gain}*w\n"
            f"disturbances:\n  w: {law}\ninitial:\n  v: 0\nmoments: [v, v^2, v^3, v^4]\n")


def _used(law: str, values: dict) -> dict:
    """The parameters the law text reads (the oracle's values include its constants)."""
    names = law.replace("{", " ").replace("}", " ").replace(",", " ").replace(":", " ").replace("[", " ")
    names = set(names.replace("]", " ").replace("-", " ").split())
    return {k: v for k, v in values.items() if k in names}


def _expected(family, values, constants=(), c=1.5):
    mean, central = _oracle(family, values, constants)
    with mpmath.workdps(60):
        return np.array([float(c * mean)] + [float(mp(c) ** k * m) for k, m in zip((2, 3, 4), central)])


def _check(row, expected, what):
    """Each entry to 1e-12 relative to its size (an exact zero to 1e-12 of the variance's scale)."""
    scale = np.abs(expected).copy()
    scale[2] = max(scale[2], abs(expected[1]) ** 1.5)     # C[v^3] of a symmetric law is 0
    assert np.all(np.abs(row - expected) <= 1e-12 * scale), f"{what}: {row} != {expected}"


@pytest.mark.parametrize("family, law, values", PARAMETRIC, ids=[f"{f}-{i}" for i, (f, _, _) in enumerate(PARAMETRIC)])
def test_parametric_law_far_from_zero_python(family, law, values, tmp_path):
    params = _used(law, values)
    module = import_generated(system_of(_spec(law, params), CENTRAL), tmp_path)
    assert module.MOMENTS == ("mean(v)", "C[v^2]", "C[v^3]", "C[v^4]")
    params = {"c": 1.5, **params}
    row = module.propagate(module.initial_moments(params=params), 1, params=params)[1]
    _check(row, _expected(family, values, set(values) - set(params)), f"{family} {law}")


# laws of numbers whose variance is far below their mean squared: (family, law text, oracle values)
CONSTANT = [
    ("normal", "{dist: normal, mean: 1, std: 1.0e-18}", {"mu": "1", "b": "1e-18"}),
    ("uniform", "{dist: uniform, low: 0.999999999999999999, high: 1.000000000000000001}",
     {"lo": "0.999999999999999999", "hi": "1.000000000000000001"}),
    ("laplace", "{dist: laplace, loc: 1, scale: 1.0e-18}", {"mu": "1", "b": "1e-18"}),
    ("gamma", "{dist: gamma, shape: 1.0e36, scale: 1.0e-18}", {"k": "1e36", "th": "1e-18"}),
    ("beta", "{dist: beta, alpha: 1.0e30, beta: 3.0e30}", {"al": "1e30", "be": "3e30"}),
    ("discrete", "{dist: discrete, values: [1, 1.000000000000000002], probs: [0.3, 0.7]}",
     {"v1": "1", "v2": "1.000000000000000002", "p": "0.3"}),
]


@pytest.mark.parametrize("gain", ["folded", "parameter"])
@pytest.mark.parametrize("family, law, values", CONSTANT, ids=[f for f, _, _ in CONSTANT])
def test_law_of_numbers_with_a_tiny_spread_adds_its_variance(family, law, values, gain, tmp_path):
    module = import_generated(system_of(_spec(law, None if gain == "folded" else {}), CENTRAL), tmp_path)
    params = {"params": {"c": 1.5}} if gain == "parameter" else {}
    row = module.propagate(module.initial_moments(**params), 1, **params)[1]
    expected = _expected(family, values, set(values))
    assert expected[1] > 0
    _check(row, expected, f"{family} {law}")


# A symmetric discrete law with parametric probabilities inside cos: E[cos(w)] = cos(1/2) whatever p is, a
# number the completion folds (it crashed: "cannot create mpf from cos(1/2)"), next to moments that depend on p.
DISCRETE_COS = """
treeringc: 1
name: dcos
parameters:
  p: 0.3
states:
  x: x + cos(th)
  th: th + w
disturbances:
  w: {dist: discrete, values: [-0.5, 0.5], probs: [p, 1 - p]}
initial:
  x: 0
  th: 0.1
moments: [x, x^2]
"""
DCOS_STEPS = 6


def _discrete_cos_oracle(p: float, steps: int = DCOS_STEPS):
    """mean(x) and C[x^2] at t = 0..steps by enumerating the 2^t paths at 60 digits."""
    from itertools import product
    with mpmath.workdps(60):
        p = mp(p)
        rows = []
        for t in range(steps + 1):
            paths = []
            for signs in product((-1, 1), repeat=t):
                th, x, weight = mp("0.1"), mp(0), mp(1)
                for s in signs:
                    x += mpmath.cos(th)
                    th += s * mp("0.5")
                    weight *= p if s < 0 else 1 - p
                paths.append((x, weight))
            mean, central = _moments(paths)
            rows.append((float(mean), float(central[0])))
    return np.array(rows)


def test_discrete_parametric_probabilities_inside_cos_python(tmp_path):
    module = import_generated(system_of(DISCRETE_COS, CENTRAL), tmp_path)
    raw = import_generated(system_of(DISCRETE_COS), tmp_path)
    for p in (0.3, 0.8):
        expected = _discrete_cos_oracle(p)
        trajectory = module.propagate(module.initial_moments(params={"p": p}), DCOS_STEPS, params={"p": p})
        got = trajectory[:, [module.INDEX["mean(x)"], module.INDEX["C[x^2]"]]]
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)
        raw_trajectory = raw.propagate(raw.initial_moments(params={"p": p}), DCOS_STEPS, params={"p": p})
        np.testing.assert_allclose(raw_trajectory[:, raw.INDEX["x"]], expected[:, 0], rtol=1e-12, atol=1e-15)


# --- the same in C, C++ and JAX --------------------------------------------------------------------------

TARGET_CASES = [PARAMETRIC[0], PARAMETRIC[2], PARAMETRIC[3], PARAMETRIC[5], PARAMETRIC[7], PARAMETRIC[9]]


def _jax_module(system, tmp_path):
    jax = pytest.importorskip("jax")    # CI installs the jax extra
    jax.config.update("jax_enable_x64", True)
    (tmp_path / "jax").mkdir(exist_ok=True)
    return import_generated(system, tmp_path / "jax", "jax")


def _trajectory(language, system, params: dict, m0, tmp_path):
    """propagate's rows (100 steps in C/C++, as the drivers of test_parameters_c run)."""
    values = [params[name] for name in (p.name for p in system.parameters)]
    if language == "jax":
        module = _jax_module(system, tmp_path)
        return np.asarray(module.propagate(np.asarray(m0), 3, params=params))
    binary = _compile(tmp_path, system, language)
    return _floats(_run(binary, values, m0, None), "propagate")


@pytest.mark.parametrize("language", ["c", "cpp", "jax"])
@pytest.mark.parametrize("family, law, values", TARGET_CASES, ids=[f for f, _, _ in TARGET_CASES])
def test_parametric_law_far_from_zero_every_target(family, law, values, language, tmp_path):
    params = _used(law, values)
    system = system_of(_spec(law, params), CENTRAL)
    params = {"c": 1.5, **params}
    m0 = import_generated(system, tmp_path).initial_moments(params=params)
    row = _trajectory(language, system, params, m0, tmp_path)[1]
    _check(row, _expected(family, values, set(values) - set(params)), f"{language}: {family} {law}")


@pytest.mark.parametrize("language", ["c", "cpp", "jax"])
def test_discrete_parametric_probabilities_inside_cos_every_target(language, tmp_path):
    system = system_of(DISCRETE_COS, CENTRAL)
    module = import_generated(system, tmp_path)
    m0 = module.initial_moments(params={"p": 0.8})
    rows = _trajectory(language, system, {"p": 0.8}, m0, tmp_path)[:4]
    got = rows[:, [module.INDEX["mean(x)"], module.INDEX["C[x^2]"]]]
    np.testing.assert_allclose(got, _discrete_cos_oracle(0.8, 3), rtol=1e-12, atol=1e-15)


# --- a parametric gamma inside cos/sin at large shapes: (1 - i s)^-k through log1p and atan -------------------

GAMMA_COS = """
treeringc: 1
name: gcos
parameters:
  k: 2.5
  th: 0.3
states:
  x: x + cos(w) + sin(w)
disturbances:
  w: {dist: gamma, shape: k, scale: th}
initial:
  x: 0
moments: [x]
"""
GAMMA_CASES = [(2.5, 0.3), (1e8, 1e-4), (1e12, 1e-7), (1e20, 1e-10)]


def _gamma_cos_oracle(k: float, th: float):
    """E[cos w + sin w] = Re + Im of (1 - i th)^-k at 60 digits, and the size of its modulus."""
    with mpmath.workdps(60):
        z = (1 - 1j * mp(th)) ** (-mp(k))
        return float(z.real + z.imag), float(abs(z))


def _assert_gamma_cos(values, k, th):
    """The angle k atan(th) carries the rounding of the inputs times k th: the bound is that conditioning."""
    expected, modulus = _gamma_cos_oracle(k, th)
    bound = 64 * np.finfo(float).eps * (1 + k * th) * modulus
    assert abs(values - expected) <= bound, (k, th, values, expected, abs(values - expected) / modulus)


@pytest.mark.parametrize("language", ["python", "c", "cpp", "jax"])
def test_parametric_gamma_inside_cos_keeps_its_digits_at_large_shapes(language, tmp_path):
    system = system_of(GAMMA_COS)
    for i, (k, th) in enumerate(GAMMA_CASES):
        params = {"k": k, "th": th}
        if language == "python":
            module = import_generated(system, tmp_path)
            value = module.propagate(module.initial_moments(params=params), 1, params=params)[1, 0]
        else:
            case = tmp_path / f"case{i}"
            case.mkdir()
            value = _trajectory(language, system, params, [0.0], case)[1, 0]
        _assert_gamma_cos(value, k, th)


def test_irrational_mean_and_a_square_of_the_disturbance(tmp_path):
    """w ~ normal(pi/4, 1e-9), v' = 0.5 v + w + w^2: w - E w = s z, so v1 - E v1 = (1 + 2m) s z + s^2 (z^2 - 1)
    (C[v^2] = a^2 + 2 b^2, C[v^3] = 6 a^2 b + 8 b^3 with a = (1 + 2m) s, b = s^2)."""
    text = ("treeringc: 1\nname: irr\nstates:\n  v: 0.5*v + w + w^2\ndisturbances:\n"
            "  w: {dist: normal, mean: pi/4, std: 1.0e-9}\ninitial:\n  v: 0\nmoments: [v, v^2, v^3]\n")
    module = import_generated(system_of(text, CENTRAL), tmp_path)
    row = module.propagate(module.initial_moments(), 1)[1]
    with mpmath.workdps(60):
        m, s = mpmath.pi / 4, mp("1e-9")
        a, b = (1 + 2 * m) * s, s ** 2
        expected = np.array([float(m + m ** 2 + b), float(a ** 2 + 2 * b ** 2), float(6 * a ** 2 * b + 8 * b ** 3)])
    np.testing.assert_allclose(row, expected, rtol=1e-13, atol=0)


@pytest.mark.parametrize("parametric", [False, True])
def test_power_times_cos_of_one_disturbance(parametric, tmp_path):
    """v' = 0.5 v + w cos(w), w ~ normal(3, 0.1): E[(w - E w)^k cos^m sin^n(w)] of the shifted atoms, against
    mpmath quadrature of the normal density (mean and variance of w cos w)."""
    law = "{dist: normal, mean: mu, std: b}" if parametric else "{dist: normal, mean: 3, std: 0.1}"
    head = "parameters:\n  mu: 3\n  b: 0.1\n" if parametric else ""
    text = (f"treeringc: 1\nname: wcos\n{head}states:\n  v: 0.5*v + w*cos(w)\ndisturbances:\n  w: {law}\n"
            "initial:\n  v: 0\nmoments: [v, v^2]\n")
    module = import_generated(system_of(text, CENTRAL), tmp_path)
    kwargs = {"params": {"mu": 3.0, "b": 0.1}} if parametric else {}
    row = module.propagate(module.initial_moments(**kwargs), 1, **kwargs)[1]
    with mpmath.workdps(40):
        def expect(g):
            return mpmath.quad(lambda z: g(3 + z / 10) * mpmath.npdf(z), [-mpmath.inf, 0, mpmath.inf])
        mean = expect(lambda w: w * mpmath.cos(w))
        variance = expect(lambda w: (w * mpmath.cos(w) - mean) ** 2)
    np.testing.assert_allclose(row, [float(mean), float(variance)], rtol=1e-13, atol=0)
