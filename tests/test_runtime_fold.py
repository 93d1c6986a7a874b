"""The step's run-time coefficients folded per moment product (treeringc/ir/fold.py) and the exponentials of a
per-step program shared (treeringc/ir/runtime.shared_exponentials): the structure every printer reads, the
error codes of the named coefficients unchanged, and the accuracy of the shared exponentials against mpmath at
50 digits. Equality of the folded step with the spec whose inputs are written in as constants is
tests/test_runtime_coefficients.py's; its cost is bench/bench_runtime_coefficients.py's."""
from __future__ import annotations

import math
from pathlib import Path

import mpmath
import pytest
import sympy
from sympy.codegen.cfunctions import expm1

from conftest import system_of
from treeringc.ir.runtime import runtime_program
from treeringc.options import Options

DATA = Path(__file__).resolve().parent / "data" / "runtime"


@pytest.mark.parametrize("central", [False, True], ids=["raw", "central"])
@pytest.mark.parametrize("name", ["unicycle_curvature", "bicycle_noisy"])
def test_each_moment_product_of_an_update_has_one_run_time_coefficient(name, central):
    system = system_of((DATA / f"{name}.yaml").read_text(), Options(central=central))
    assert system.folded_atoms, "nothing was folded"
    for terms in system.updates:
        read = [t for t in terms if any(t.input_powers)]
        assert all(sum(t.input_powers) == 1 for t in read), "a term multiplies several run-time atoms"
        assert len({t.factors for t in read}) == len(read), "two terms of one update share their moments"
    for j in system.folded_atoms:
        atom = system.input_atoms[j]
        assert atom.kind == "computed" and j not in system.computed_atoms
        assert all(k in system.computed_atoms for k in atom.reads)
        assert set(atom.inputs_read) <= set(system.inputs)


@pytest.mark.parametrize("central", [False, True], ids=["raw", "central"])
def test_the_named_coefficients_keep_their_checks_and_the_folded_ones_have_none(central):
    from treeringc import render
    system = system_of((DATA / "bicycle_noisy.yaml").read_text(), Options(central=central))
    (source,) = [f.content for f in render(system, "c") if f.name.endswith(".c")]
    # the step's program: in propagate's blocked layout, the checks are in NAME_coefficients_ before NAME_advance_
    start = source.index("_coefficients_(") if "_coefficients_(" in source else source.index("_advance_(")
    step = source[start:source.index("int bicycle_noisy_step(")]
    codes = sorted(int(line.rsplit("return ", 1)[1].split(";")[0]) for line in step.splitlines()
                   if "== 0.0)) return" in line)
    assert codes == list(range(1, len(system.computed_atoms) + 1))
    texts = [system.input_atoms[j].text for j in system.computed_atoms]
    assert "sqrt(v)" in texts and not any(system.input_atoms[j].folded for j in system.computed_atoms)


def _evaluated(program, values: dict) -> dict:
    """The program run in doubles (math's exp and expm1), as the generated code runs it."""
    env = dict(values)
    for name, value in program.assignments:
        symbols = sorted(value.free_symbols, key=str)
        env[name] = sympy.lambdify(symbols, value, modules=[{"expm1": math.expm1}, "math"])(
            *[env[str(s)] for s in symbols])
    return env


def test_powers_of_one_symbol_are_one_product_each_and_the_same_numbers():
    """x^2 ... x^16 at several exponents (the central law moments' polynomials in one expm1), and u^2, u^3:
    each power one product of the power before, defined once; the C printer's x^n was (x * x * ... * x) from
    the left, the chain's roundings in the same order, so the values are bit for bit those products."""
    x, u = sympy.symbols("x u", real=True)
    outputs = [("b0", x ** 2 + 3 * x ** 5), ("b1", u ** 3 * x ** 16 / 7), ("b2", expm1(-u ** 2) * x ** 9)]
    program = runtime_program([("u0", x), ("u1", u)], outputs, "q", per_step=True)
    powers = [value for _, value in program.assignments for value in value.atoms(sympy.Pow)]
    assert all(p.exp == 2 for p in powers), powers            # only the chains' first squares are left
    assert len({p for p in powers}) == len(powers) == 2       # x^2 and u^2, once each
    products = [value for _, value in program.temporaries if value.is_Mul and len(value.args) == 2
                and all(a.is_Symbol for a in value.args)]
    assert len(products) == 14 + 1                            # x^3 .. x^16 and u^3, one product each
    env = _evaluated(program, {"u0": 1.0 + 2.0 ** -30, "u1": 0.3})

    def left_product(value, n):
        total = value
        for _ in range(n - 1):
            total = total * value
        return total
    xv, uv = 1.0 + 2.0 ** -30, 0.3
    assert env["b0"] == left_product(xv, 2) + 3 * left_product(xv, 5)
    assert env["b1"] == pytest.approx(float(sympy.Rational(3, 10) ** 3 * sympy.Float(xv, 40) ** 16 / 7), rel=1e-15)
    assert env["b2"] == pytest.approx(math.expm1(-0.09) * xv ** 9, rel=1e-15)


@pytest.mark.parametrize("x", [1e-12, 1e-6, 3e-3, 0.2, 1.0, 4.0, 30.0, 300.0])
def test_shared_exponentials_are_accurate_at_any_argument(x):
    """exp(-n x/7) and expm1(-n x/7) for n = 1, 4, 9, 16 (E[cos(k c w)] of a normal w, k = 1..4), 2, 3, 25 and
    64 (sums of doublings), from one exp and one expm1 of u = -x/7: against the 50-digit values at the double u
    the program computes (the argument's own rounding is the direct call's too), exp(n u) within 1.5 n + 1
    half-ulps and expm1(n u) within 2 log2(n) + 2 (the bounds docs/spec-format.md states)."""
    u = sympy.Symbol("u", real=True)
    multiples = (1, 2, 3, 4, 9, 16, 25, 64)
    outputs = [(f"e{n}", sympy.exp(-n * u / 7)) for n in multiples]
    outputs += [(f"m{n}", expm1(-n * u / 7)) for n in multiples]
    program = runtime_program([("u0", u)], outputs, "q", per_step=True)
    calls = [value for _, value in program.assignments if isinstance(value, (sympy.exp, expm1))]
    assert len(calls) == 2 and calls[0].args[0] == calls[1].args[0], "the exponentials were not shared"
    argument = sympy.lambdify([sympy.Symbol("u0", real=True)], calls[0].args[0], "math")(x)
    env = _evaluated(program, {"u0": x})
    mpmath.mp.dps = 50
    for n in multiples:
        for kind, exact, bound in (("e", mpmath.exp(n * mpmath.mpf(argument)), 1.5 * n + 1),
                                   ("m", mpmath.expm1(n * mpmath.mpf(argument)), 2 * math.log2(n) + 2)):
            if abs(exact) < 1e-290:      # underflows in double, as the direct call does
                continue
            error = abs(env[f"{kind}{n}"] - exact) / abs(exact) / 2.0 ** -53
            assert error <= bound, (kind, n, float(error))


@pytest.mark.parametrize("x", [1e-12, 1e-6, 1e-3, 0.2, 1.0, 4.0, 30.0])
def test_law_moments_that_vanish_at_zero_spread_keep_their_digits(x):
    """E[sin(c w)^k] of a normal w (k = 2, 4, 6: sums of exponentials that vanish at c s = 0, as (c s)^k) and
    E[cos(c w)^2 sin(c w)^2], as the step program computes them in doubles from u0 = c^2 s^2: within 1e-13
    relative of the 50-digit closed form at any spread, where the exponentials summed in doubles lose every
    digit below c s ~ 1e-4 (the central bicycle's equality with its frozen spec depended on E[sin^4])."""
    from treeringc.ir.parameters import _small_at_zero_spread
    u = sympy.Symbol("u", real=True)
    q = {k: sympy.exp(-sympy.Rational(k * k, 2) * u) for k in range(7)}    # E[cos(k c w)], E[sin(k c w)] = 0
    laws = {"s2": (1 - q[2]) / 2, "s4": sympy.Rational(3, 8) - q[2] / 2 + q[4] / 8,
            "s6": sympy.Rational(5, 16) - sympy.Rational(15, 32) * q[2] + sympy.Rational(3, 16) * q[4] - q[6] / 32,
            "c2s2": (1 - q[4]) / 8}
    outputs = [(name, _small_at_zero_spread(value)) for name, value in laws.items()]
    assert all(not value.has(sympy.exp) for _, value in outputs), "a vanishing law moment kept its exponentials"
    program = runtime_program([("u0", u)], outputs, "q", per_step=True)
    env = _evaluated(program, {"u0": x})
    mpmath.mp.dps = 50
    exact_u = mpmath.mpf(x)
    for name, value in laws.items():
        exact = sympy.lambdify([u], value, "mpmath")(exact_u)
        assert abs(env[name] - exact) <= 1e-13 * abs(exact), (name, float(exact), env[name])


def test_stable_form_merges_exactly_the_cancelling_pairs():
    """a*exp(x) - a becomes a*expm1(x) and a*cos(x) - a becomes -2a*sin(x/2)^2, at any depth, whatever the
    number types of the pair (0.5 and -1/2 cancel in SymPy's sum); terms that only look alike stay."""
    from treeringc.ir.runtime import stable_form
    x, y, a = sympy.symbols("x y a", real=True)
    half = sympy.Rational(1, 2)
    assert stable_form(a * sympy.exp(x) - a) == a * expm1(x)
    assert stable_form(sympy.Float(0.5) * sympy.exp(x) - half) == sympy.Float(0.5) * expm1(x)
    assert stable_form(3 * y * sympy.cos(x) - 3 * y + 1) == 1 - 6 * y * sympy.sin(x / 2) ** 2
    assert stable_form(sympy.cos(y * (a * sympy.exp(x) - a))) == sympy.cos(y * a * expm1(x))
    assert stable_form(sympy.cos(x) - 1 + sympy.exp(y) * a) == a * sympy.exp(y) - 2 * sympy.sin(x / 2) ** 2
    for expr in [a * sympy.exp(x) - y, a * sympy.exp(x) - 2 * a, sympy.exp(x) - sympy.exp(y), sympy.exp(x) + 1,
                 sympy.cos(x) - 2, sympy.cos(x) * y - sympy.Rational(1, 2) * x]:
        assert stable_form(expr) == expr
