"""E[w^k e^{i omega w}] of every law family, written once over an arithmetic.

Takes a family name, its exact parameters (a dict), a power k, a frequency omega and one of the two
arithmetics of `arithmetic` (NUMERIC: omega an mpmath number at the working precision; SYMBOLIC: omega a
SymPy expression of the parameters); gives E[w^k e^{i omega w}] as that arithmetic's complex value. So the
numbers folded at compile time and the closed forms the generated code evaluates at run time are one formula
(tests/test_parameters.py checks the two agree on every family). Each family is a location-scale shift of a
standard variable V, E[(c + h V)^k e^{i omega (c + h V)}] = e^{i omega c} sum_j C(k, j) c^(k-j) h^j
E[V^j e^{i omega h V}], with V's moment in closed form:

- normal: E[Z^j e^{itZ}] = e^{-t^2/2} sum_{l even} C(j, l) (it)^(j-l) (l-1)!!;
- gamma (and exponential, shape 1): (shape)_j (1 - is)^-(shape + j);
- laplace: the difference of two independent unit exponentials, a convolution of two gamma moments;
- uniform (about its midpoint): V uniform on [-1, 1], by parts or a power series (numeric), sinc (k = 0);
- beta: (alpha)_k / (alpha + beta)_k 1F1(alpha + k; alpha + beta + k; i omega), numeric only;
- point and discrete: finite sums of v^k e^{i omega v}.
"""
from __future__ import annotations

from math import comb
from typing import Callable, Dict


def _affine(a, loc, scale, k: int, omega, standard: Callable):
    """E[(loc + scale V)^k e^{i omega (loc + scale V)}] from standard(j, t) = E[V^j e^{i t V}]."""
    if a.is_zero(loc):      # loc^(k-j) = 0 but for j = k, and e^{i omega loc} = 1
        return standard(k, omega * scale) * scale ** k
    total = a.zero
    for j in range(k + 1):
        total = total + standard(j, omega * scale) * (comb(k, j) * loc ** (k - j) * scale ** j)
    return a.expi(omega * loc) * total


def _standard_normal(a, k: int, t):
    """E[Z^k e^{i t Z}] = e^{-t^2/2} sum_{l even} C(k, l) (i t)^(k-l) (l-1)!!."""
    total = a.zero
    for l in range(0, k + 1, 2):
        total = total + a.i_power(k - l) * (comb(k, l) * a.double_factorial(l - 1) * t ** (k - l))
    return total if a.is_zero(t) else total * a.exp(-t ** 2 / 2)


def _standard_gamma(a, shape, k: int, s):
    """Gamma(shape, scale 1): E[G^k e^{isG}] = (shape)_k (1 - i s)^-(shape + k)."""
    return a.one_minus_i_power(s, shape + k) * a.product([shape + r for r in range(k)])


def _standard_laplace(a, k: int, s):
    """L = E1 - E2 with E1, E2 independent unit exponentials."""
    one = a.real(1)
    total = a.zero
    for r in range(k + 1):
        term = _standard_gamma(a, one, r, s) * _standard_gamma(a, one, k - r, -s)
        total = total + term * (comb(k, r) * (-1) ** (k - r))
    return total


def _point(a, p, k: int, omega):
    v = a.real(p["value"])
    return a.expi(omega * v) * v ** k


def _discrete(a, p, k: int, omega):
    total = a.zero
    for v, pr in zip(p["values"], a.probabilities(p["probs"])):
        v = a.real(v)
        total = total + a.expi(omega * v) * (pr * v ** k)
    return total


def _normal(a, p, k: int, omega):
    return _affine(a, a.real(p["mean"]), a.sqrt(a.real(p["var"])), k, omega, lambda j, t: _standard_normal(a, j, t))


def _gamma(a, p, k: int, omega):
    shape = a.real(p["shape"])
    return _affine(a, a.real(0), a.real(p["scale"]), k, omega, lambda j, s: _standard_gamma(a, shape, j, s))


def _exponential(a, p, k: int, omega):
    one = a.real(1)
    return _affine(a, a.real(0), 1 / a.real(p["rate"]), k, omega, lambda j, s: _standard_gamma(a, one, j, s))


def _laplace(a, p, k: int, omega):
    return _affine(a, a.real(p["loc"]), a.real(p["scale"]), k, omega, lambda j, s: _standard_laplace(a, j, s))


def _uniform(a, p, k: int, omega):
    """U = c + h V, c the midpoint and h the half-width (both exact), V uniform on [-1, 1]."""
    low, high = p["low"], p["high"]
    return _affine(a, a.real((low + high) / 2), a.real((high - low) / 2), k, omega, a.uniform_unit)


def _beta(a, p, k: int, omega):
    alpha, beta = a.real(p["alpha"]), a.real(p["beta"])
    raw = a.product([(alpha + r) / (alpha + beta + r) for r in range(k)])
    if a.is_zero(omega):
        return a.complex(raw)
    return a.hyp1f1(alpha + k, alpha + beta + k, omega) * raw


_FAMILIES: Dict[str, Callable] = {"point": _point, "discrete": _discrete, "normal": _normal, "uniform": _uniform,
                                  "beta": _beta, "gamma": _gamma, "exponential": _exponential, "laplace": _laplace}


def characteristic_moment(a, family: str, p, k: int, omega):
    """E[w^k e^{i omega w}] of w ~ family(p) in arithmetic `a` (raises NoRunTimeClosedForm in SYMBOLIC where
    the family has no run-time closed form)."""
    compute = _FAMILIES.get(family)
    if compute is None:
        raise AssertionError(f"unknown family {family}")
    return compute(a, p, k, omega)
