"""Every law family at the extremes of its parameters and at high frequencies, against references computed
independently: SymPy's exact integration (uniform, integer beta), mpmath quadrature at high precision with
the oscillations split into pieces, exact closed forms of the raw moments (rationals), and the Laplace law's
characteristic function by another derivation than the compiler's."""
from __future__ import annotations

from fractions import Fraction

import mpmath
import pytest
import sympy

from treeringc.laws.distributions import WORKING_DIGITS, Law, mixed_moment
from treeringc.errors import Location

R = sympy.Rational
HERE = Location("test.yaml")
W = sympy.Symbol("w", real=True)


def law(family, **params):
    return Law(family, tuple(params.items()), HERE)


def trig_integrand(power, trig, omega_scale=1):
    expr = W ** power
    for freq, m, n in trig:
        expr *= sympy.cos(sympy.Rational(freq.numerator, freq.denominator) * W) ** m
        expr *= sympy.sin(sympy.Rational(freq.numerator, freq.denominator) * W) ** n
    return expr


def to_mp(expr, digits: int = 80) -> mpmath.mpf:
    with mpmath.workdps(digits):
        return mpmath.mpf(sympy.Float(sympy.N(expr, digits), digits)._mpf_) if expr != 0 else mpmath.mpf(0)


def close(value, reference, scale, digits=30):
    """Agreement to `digits` digits relative to the moment's natural size (E|w|^k, 1 for trig moments)."""
    with mpmath.workdps(100):
        return abs(mpmath.mpf(value) - reference) <= mpmath.mpf(10) ** -digits * max(scale, abs(reference))


# --- uniform: exact integrals by SymPy, omega * width up to 1e4 ------------------------------------------

UNIFORM_CASES = [
    (0, 150, 0, ((Fraction(1), 1, 0),)), (0, 120, 0, ((Fraction(1), 1, 0),)), (14, 175, 0, ((Fraction(1), 1, 0),)),
    (0, 1000, 0, ((Fraction(1), 1, 0),)), (0, 10000, 0, ((Fraction(1), 0, 1),)), (-5000, 5000, 2, ((Fraction(1), 1, 0),)),
    (0, 92, 0, ((Fraction(1), 3, 0),)), (0, 400, 1, ((Fraction(1), 1, 1),)), (3, 5, 4, ((Fraction(2000), 1, 0),)),
    (-1, 2, 3, ()), (10**6, 10**6 + 1, 3, ((Fraction(1), 1, 0),)), (0, 2000, 2, ((Fraction(5, 2), 2, 1),)),
]


@pytest.mark.parametrize("low, high, power, trig", UNIFORM_CASES)
def test_uniform_against_exact_integration(low, high, power, trig):
    exact = sympy.integrate(trig_integrand(power, trig), (W, low, high)) / (high - low)
    reference = to_mp(exact)
    scale = max(abs(low), abs(high)) ** power / (power + 1)
    with mpmath.workdps(80):
        assert close(mixed_moment(law("uniform", low=R(low), high=R(high)), power, trig), reference, scale)


def test_uniform_of_astronomical_width_is_its_closed_form_and_fast():
    value = mixed_moment(law("uniform", low=R(0), high=R(10) ** 300), 0, ((Fraction(1), 1, 0),))
    with mpmath.workdps(400):
        reference = mpmath.sin(mpmath.mpf(10) ** 300) / mpmath.mpf(10) ** 300
    assert close(value, reference, 0, digits=40)


# --- beta: exact integration for integer parameters, split quadrature otherwise ---------------------------

@pytest.mark.parametrize("alpha, beta, power, trig", [
    (2, 2, 0, ((Fraction(150), 1, 0),)), (2, 2, 0, ((Fraction(10000), 1, 0),)), (1, 1, 2, ((Fraction(3000), 0, 1),)),
    (3, 1, 1, ((Fraction(500), 2, 1),)), (2, 5, 3, ()), (1, 5, 0, ((Fraction(800), 1, 0),)),
])
def test_beta_with_integer_parameters_against_exact_integration(alpha, beta, power, trig):
    density = W ** (alpha - 1) * (1 - W) ** (beta - 1) / sympy.beta(alpha, beta)
    exact = sympy.integrate(sympy.expand(density * trig_integrand(power, trig)), (W, 0, 1))
    reference = to_mp(exact)
    with mpmath.workdps(60):
        assert close(mixed_moment(law("beta", alpha=R(alpha), beta=R(beta)), power, trig), reference, 1e-3)


def split_quad(f, low, high, pieces, method="tanh-sinh"):
    edges = mpmath.linspace(low, high, pieces + 1)
    return mpmath.fsum(mpmath.quad(f, [edges[i], edges[i + 1]], method=method) for i in range(pieces))


def beta_series(a, b, k: int, s, digits: int = 250):
    """E[B^k e^{isB}] = sum_n (is)^n / n! E[B^(k+n)] summed directly at `digits` digits (the terms reach
    e^|s|, so 250 digits leave well over 100 for |s| <= 200)."""
    with mpmath.workdps(digits):
        moment = mpmath.mpf(1)
        for r in range(k):
            moment *= (a + r) / (a + b + r)
        total, term, n = mpmath.mpc(0), mpmath.mpc(1), 0
        while n < 10 * abs(s) + 200:
            total += term * moment
            moment *= (a + k + n) / (a + b + k + n)
            n += 1
            term *= mpmath.mpc(0, s) / n
        return total


@pytest.mark.parametrize("alpha, beta, omega, power", [
    (R(1, 2), R(5, 2), 150, 0), (R(1, 2), R(1, 2), 200, 1), (R(7, 3), R(1, 10), 120, 2), (R(10), R(1000), 200, 3),
])
def test_beta_with_fractional_parameters_against_a_direct_high_precision_series(alpha, beta, omega, power):
    """Independent of the implementation's 1F1: the defining series, summed at 250 digits. (Split quadrature
    agrees to 1e-23 where the density is mildly singular, and only to 1e-5 for beta = 1/10, whose
    (1 - x)^-0.9 defeats it; the series has no such trouble.)"""
    with mpmath.workdps(260):
        a, b = mpmath.mpf(alpha.p) / alpha.q, mpmath.mpf(beta.p) / beta.q
        reference = mpmath.re(beta_series(a, b, power, omega))
    value = mixed_moment(law("beta", alpha=alpha, beta=beta), power, ((Fraction(omega), 1, 0),))
    assert close(value, reference, 1e-3, digits=40)


# --- normal: quadrature in the standardised variable ------------------------------------------------------

@pytest.mark.parametrize("mean, std, omega, power", [
    (R(0), R(1), 30, 0), (R(10) ** 6, R(1, 10) ** 6, 1, 2), (R(-3), R(2), 7, 3), (R(10) ** 100, R(1), 0, 1),
    (R(0), R(10) ** 200, 0, 2), (R(1, 10) ** 200, R(1, 10) ** 250, 10 ** 240, 0),
])
def test_normal_against_quadrature(mean, std, omega, power):
    # a phase omega * mean of 1e40 needs 40 more digits on top of the 30 compared
    with mpmath.workdps(45 + max(0, len(str(int(abs(omega * mean)))))):
        mu, sigma = mpmath.mpf(mean.p) / mean.q, mpmath.mpf(std.p) / std.q
        scale = max(abs(mu), sigma) ** power
        # integrated in units of the moment's size: tanh-sinh's error estimate is absolute, and an integrand
        # of size 1e400 kept it refining to its last level (4 s for E[w^2] at std 1e200, 0.5 s so)
        f = lambda z: (mu + sigma * z) ** power * mpmath.cos(omega * (mu + sigma * z)) * mpmath.npdf(z) / scale
        reference = split_quad(f, -14, 14, max(16, int(omega * sigma * 5))) * scale
        value = mixed_moment(law("normal", mean=mean, var=std ** 2), power,
                             ((Fraction(omega), 1, 0),) if omega else ())
        assert close(value, reference, scale, digits=30)


# --- gamma, exponential, laplace: exact raw moments and closed forms at extreme parameters -----------------

@pytest.mark.parametrize("shape, scale", [
    (R(10) ** 120, R(1, 10) ** 120), (R(10) ** 101, R(1)), (R(1, 10) ** 300, R(10) ** 5), (R(1, 10) ** 10, R(10) ** 250),
    (R(10) ** 300, R(1, 10) ** 299),
])
@pytest.mark.parametrize("power", [1, 2, 5])
def test_gamma_raw_moments_are_the_exact_rising_factorial(shape, scale, power):
    exact = scale ** power * sympy.rf(shape, power)
    value = mixed_moment(law("gamma", shape=shape, scale=scale), power)
    with mpmath.workdps(80):
        assert close(value, to_mp(exact), 0, digits=WORKING_DIGITS - 5)


@pytest.mark.parametrize("shape, scale, omega", [
    (R(10) ** 120, R(1, 10) ** 120, 1), (R(10) ** 60, R(1, 10) ** 50, 1), (R(1, 10) ** 300, R(1), 3), (R(5, 2), R(3), 1000),
])
def test_gamma_characteristic_function_at_extremes(shape, scale, omega):
    """Re (1 - i omega scale)^-shape evaluated directly at 400 digits (where nothing cancels)."""
    with mpmath.workdps(400):
        a, t = mpmath.mpf(shape.p) / shape.q, omega * mpmath.mpf(scale.p) / scale.q
        reference = mpmath.re(mpmath.exp(-a * mpmath.log(1 - 1j * t)))
    value = mixed_moment(law("gamma", shape=shape, scale=scale), 0, ((Fraction(omega), 1, 0),))
    assert close(value, reference, 1, digits=40)


@pytest.mark.parametrize("rate", [R(1, 10) ** 300, R(10) ** 300, R(3)])
def test_exponential_moments_at_extreme_rates(rate):
    for power in (1, 3):
        value = mixed_moment(law("exponential", rate=rate), power)
        with mpmath.workdps(80):
            assert close(value, to_mp(sympy.factorial(power) / rate ** power), 0, digits=45)
    with mpmath.workdps(100):
        t = 1 / (mpmath.mpf(rate.p) / rate.q)
        reference = mpmath.re(1 / (1 - 1j * t))
    assert close(mixed_moment(law("exponential", rate=rate), 0, ((Fraction(1), 1, 0),)), reference, 1, digits=40)


def laplace_by_symmetric_exponentials(mu, b, omega, power):
    """E[(mu + b L)^power cos(omega (mu + b L))] for a standard Laplace L written as S E, E a unit exponential
    and S = +-1 with probability 1/2 (the compiler writes L = E1 - E2, a difference of two exponentials):
    E[L^j e^{isL}] = j!/2 ((1 - is)^-(j+1) + (-1)^j (1 + is)^-(j+1)), term by term of the binomial."""
    s = omega * b
    total = mpmath.mpc(0)
    for j in range(power + 1):
        standard = mpmath.factorial(j) * ((1 - 1j * s) ** -(j + 1) + (-1) ** j * (1 + 1j * s) ** -(j + 1)) / 2
        total += mpmath.binomial(power, j) * mu ** (power - j) * b ** j * standard
    return mpmath.re(mpmath.expj(omega * mu) * total)


def laplace_by_quadrature(mu, b, omega, power):
    f = lambda z: (mu + b * z) ** power * mpmath.cos(omega * (mu + b * z)) * mpmath.exp(-abs(z)) / 2
    # |z| > 90 holds e^-90 z^2 < 1e-35 of the mass; Gauss-Legendre on pieces of about one period
    # agrees with tanh-sinh over [-150, 150] to 36 digits here, four times faster.
    pieces = max(8, int(omega * b * 24))
    return split_quad(f, -90, 0, pieces, "gauss-legendre") + split_quad(f, 0, 90, pieces, "gauss-legendre")


@pytest.mark.parametrize("loc, scale, omega, power", [
    (R(10) ** 8, R(1, 10) ** 8, 1, 2), (R(0), R(10) ** 200, 0, 2), (R(1, 3), R(1, 2), 200, 1), (R(-2), R(3), 5, 3),
])
def test_laplace_against_its_symmetric_exponential_form(loc, scale, omega, power):
    """Against a closed form of another derivation than the compiler's (the quadrature of
    test_laplace_against_quadrature agrees with it to 31 digits or more at each of these cases, at up to 19
    CPU-seconds a case at omega * scale = 100)."""
    with mpmath.workdps(60):
        mu, b = mpmath.mpf(loc.p) / loc.q, mpmath.mpf(scale.p) / scale.q
        reference = laplace_by_symmetric_exponentials(mu, b, omega, power)
        value = mixed_moment(law("laplace", loc=loc, scale=scale), power, ((Fraction(omega), 1, 0),) if omega else ())
        assert close(value, reference, max(abs(mu), b) ** power, digits=30)


def test_laplace_against_quadrature():
    """The quadrature itself, at the case where it is quick (one period over the mass): the compiler's value and
    the symmetric-exponential form both agree with it."""
    loc, scale, omega, power = R(10) ** 8, R(1, 10) ** 8, 1, 2
    with mpmath.workdps(60):
        mu, b = mpmath.mpf(loc.p) / loc.q, mpmath.mpf(scale.p) / scale.q
        reference = laplace_by_quadrature(mu, b, omega, power)
        value = mixed_moment(law("laplace", loc=loc, scale=scale), power, ((Fraction(omega), 1, 0),))
        assert close(value, reference, max(abs(mu), b) ** power, digits=30)
        assert close(laplace_by_symmetric_exponentials(mu, b, omega, power), reference, max(abs(mu), b) ** power,
                     digits=30)


@pytest.mark.parametrize("value, omega", [(R(10) ** 300, 1), (R(1, 10) ** 300, 10 ** 300), (R(-7, 3), 10 ** 6)])
def test_point_and_discrete_laws_at_huge_arguments(value, omega):
    with mpmath.workdps(700):
        v = mpmath.mpf(value.p) / value.q
        reference = mpmath.cos(omega * v)
        mixed_reference = reference / 4 + mpmath.mpf(3) / 4
    assert close(mixed_moment(law("point", value=value), 0, ((Fraction(omega), 1, 0),)), reference, 1, digits=40)
    mixed = law("discrete", values=(value, R(0)), probs=(R(1, 4), R(3, 4)))
    assert close(mixed_moment(mixed, 0, ((Fraction(omega), 1, 0),)), mixed_reference, 1, digits=40)


# --- the invariant ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("family, params", [
    ("uniform", dict(low=R(0), high=R(10) ** 5)), ("beta", dict(alpha=R(2), beta=R(2))),
    ("normal", dict(mean=R(0), var=R(10) ** 4)), ("laplace", dict(loc=R(0), scale=R(100))),
    ("gamma", dict(shape=R(10) ** 150, scale=R(1, 10) ** 150)),
])
def test_trigonometric_moments_are_bounded_by_one_at_every_frequency(family, params):
    for omega in (Fraction(1), Fraction(115), Fraction(150), Fraction(1000), Fraction(10 ** 4)):
        for m, n in ((1, 0), (0, 1), (3, 0), (2, 2)):
            assert abs(mixed_moment(law(family, **params), 0, ((omega, m, n),))) <= 1


def test_a_trigonometric_moment_past_one_is_an_internal_error_not_output(monkeypatch):
    from treeringc.laws import distributions

    distributions._char_moment_cached.cache_clear()
    monkeypatch.setattr(distributions, "_char_moment_cached", lambda *args: (mpmath.mpc(3), mpmath.mpf(1)))
    with pytest.raises(AssertionError, match=r"E\[cos\(w\)\^1\] of uniform\(low=0, high=1\) is 3.0, outside \[-1, 1\]"):
        mixed_moment(law("uniform", low=R(0), high=R(1)), 0, ((Fraction(1), 1, 0),))
