"""The printers' quick paths (treeringc/backends/shared/plain_printing.py) give SymPy's own text: symbols times a
number printed without SymPy's _print_Mul, sums of such without _print_Add's precedence test, and an expression
printed with its symbols renamed without building expr.xreplace(renamed), in every printer that has them; and the fold's comparison of coefficient sums
by their terms (treeringc/ir/fold.py) decides as SymPy's comparison of the sums would. The generated files of
the specs are compared byte for byte with the SymPy paths' in the helper's report, not here (minutes)."""
from __future__ import annotations

import itertools
from pathlib import Path

import pytest
import sympy
from sympy.codegen.cfunctions import expm1

from treeringc import build_system, load_spec
from treeringc.backends.c.printer import CPrinter, CProgramPrinter, CStepProgramPrinter
from treeringc.backends.casadi.printer import CasadiPrinter
from treeringc.backends.cpp.printer import CppPrinter, CppProgramPrinter, CppStepProgramPrinter
from treeringc.backends.jax.printer import JaxPrinter, JaxProgramPrinter
from treeringc.backends.shared import c_coefficients
from treeringc.backends.shared.plain_printing import PlainProducts, order_kept
from treeringc.backends.shared.python_family import ProgramPrinter, PythonPrinter, ScalarPowerPrinter
from treeringc.ir import fold

ROOT = Path(__file__).resolve().parent.parent
PRINTERS = {"c": CPrinter, "c_float": lambda: CPrinter("float"), "c_program": CProgramPrinter,
            "c_step_program": CStepProgramPrinter, "c_step_program_float": lambda: CStepProgramPrinter("float"),
            "cpp": CppPrinter, "cpp_program": CppProgramPrinter, "cpp_step_program": CppStepProgramPrinter,
            "python": PythonPrinter, "python_scalar": ScalarPowerPrinter, "python_program": ProgramPrinter,
            "jax": JaxPrinter, "jax_program": JaxProgramPrinter, "casadi": CasadiPrinter}


def sympy_text(printer, expr, renamed=None) -> str:
    """What SymPy's own printing gives: its _print_Mul, and the renamed expression built by xreplace."""
    original = type(printer)._print_Mul, type(printer)._print_Add

    def sympy_mul(self, e, **kwargs):
        return super(PlainProducts, self)._print_Mul(e, **kwargs)

    def sympy_add(self, e, order=None):
        return super(PlainProducts, self)._print_Add(e, order)

    def sympy_order(self, e, order=None):
        return super(PlainProducts, self)._as_ordered_terms(e, order)

    kind = type(printer)
    original += (kind._as_ordered_terms,)
    kind._print_Mul, kind._print_Add, kind._as_ordered_terms = sympy_mul, sympy_add, sympy_order
    try:
        return printer.doprint(expr.xreplace(renamed) if renamed else expr)
    finally:
        kind._print_Mul, kind._print_Add, kind._as_ordered_terms = original


x, y, z = sympy.symbols("x y z", real=True)
NUMBERS = [sympy.Float(0.5, 30), sympy.Float(-0.5, 30), sympy.Float(1.0, 30), sympy.Float(-1.0, 30),
           sympy.Float(6.0966316110349e-06, 30), sympy.Float(-3.7e12, 30), sympy.Float(1e-300, 30),
           sympy.Float(2.5), sympy.Integer(2), sympy.Integer(-3), sympy.Rational(1, 3), sympy.Rational(-2, 7)]
reserved = sympy.Symbol("int", real=True), sympy.Symbol("lambda", real=True)
EXPRESSIONS = ([n * s for n in NUMBERS for s in (x, *reserved)] + [-x, 2 * x * y, -0.25 * x * y, 0.5 * x ** 2,
               -0.5 / x, 0.5 * x + 0.25 * y, -0.5 * x - 0.75 * y * z, 3 * sympy.cos(x) - 0.5 * x,
               0.1 * (x + y), sympy.pi * x, -sympy.pi * x, 2 * sympy.pi * x, x / 2, -x / 3,
               0.5 * expm1(-0.25 * x ** 2), sympy.exp(-2 * x) * 0.5 - 0.5 * y, (0.5 * x) ** 2 + 1.5 * x,
               x * y, -x * y * z, 1.0 * x * y, -1.0 * x * y, -2 * y * x, 3.5 * z * y * x, x * reserved[0],
               x - y, -x - y + 2, 0.5 - x, -0.5 + x * y - 3 * z ** 2, x + 1 / y, x * y / z + 0.5,
               sympy.Rational(1, 3) * x * y - y, x - sympy.cos(y), 2 * x - sympy.pi, -sympy.oo * x + y,
               x ** 2 * y - x * y ** 2 + 0.25 * x * y * z, (x < y) | (y < 0.5 * z)])


@pytest.mark.parametrize("name", sorted(PRINTERS))
def test_products_and_sums_print_as_sympy_prints_them(name):
    printer = PRINTERS[name]()
    for expr in EXPRESSIONS:
        assert printer.doprint(expr) == sympy_text(printer, expr), expr


def test_the_quick_product_is_taken_for_symbols_times_a_float_or_an_integer_only():
    from treeringc.backends.shared.plain_printing import _number_times_symbols
    taken = [expr for expr in EXPRESSIONS if expr.is_Mul and _number_times_symbols(expr)]
    assert sympy.Float(0.5, 30) * x in taken and sympy.Integer(-3) * x in taken and -x in taken
    assert 2 * x * y in taken and x * y in taken
    assert sympy.Rational(1, 3) * x not in taken and 0.5 * x ** 2 not in taken and sympy.pi * x not in taken


q = sympy.symbols("q0 q1 q2 q10 q189 qb0 u0 u1", real=True)


@pytest.mark.parametrize("name", ["c_step_program", "cpp_step_program", "python_program", "jax_program", "casadi"])
def test_a_renamed_expression_prints_as_its_xreplace_prints(name):
    """Every 11th renaming of up to four symbols among q<k>, u<i> (order kept or not) on sums, products, powers and
    calls: doprint_renamed's text is that of the expression xreplace builds."""
    printer = PRINTERS[name]()
    q0, q1, q2, q10, q189, qb0, u0, u1 = q
    expressions = [q0 + q10, q10 + q2, 0.5 * q0 - 0.25 * q189 * u0, q1 * q2 - q10 ** 2, sympy.cos(u0) * q0 + u1,
                   -q0, 3 * q2 * qb0, sympy.tan(u1), 0.5 * q10 + 0.5 * q2 + 0.5 * qb0, q0 / (q1 + q2)]
    targets = [sympy.Symbol(n, real=True) for n in ("rc0", "rc1", "rc12", "rc3", "a2", "u0", "b7", "c->a1")]
    for expr in expressions:
        symbols = sorted(expr.free_symbols, key=str)
        for chosen in itertools.islice(itertools.permutations(targets, len(symbols)), 0, None, 11):
            renamed = dict(zip(symbols, chosen))
            assert printer.doprint_renamed(expr, renamed) == sympy_text(printer, expr, renamed), (expr, renamed)


def random_sums(count: int, seed: int = 2026):
    """Sums of 3-8 terms c * monomial over five symbols: coefficients of both signs (Floats, Integers, Rationals,
    some equal as doubles), repeated exponent patterns, and now and then a number, a cos or a negative power."""
    import random
    chooser = random.Random(seed)
    symbols = sympy.symbols("m3 m10 m2 zc0 zc11", real=True)
    coefficients = [sympy.Float(0.5, 30), sympy.Float(-0.5, 30), sympy.Float(1 / 3, 30), sympy.Float(-2.25, 30),
                    sympy.Float(0.1, 30), sympy.Float("0.1000000000000000000001", 30), sympy.Integer(3),
                    sympy.Integer(-6), sympy.Integer(15), sympy.Rational(1, 3), sympy.Rational(-5, 2), sympy.Integer(1),
                    sympy.Integer(-1)]
    sums = []
    for _ in range(count):
        terms = []
        for _ in range(chooser.randint(3, 8)):
            monomial = sympy.Mul(*[s ** chooser.randint(0, 3) for s in chooser.sample(symbols, chooser.randint(0, 3))])
            odd = chooser.random()
            if odd < 0.05:
                monomial = sympy.cos(monomial)
            elif odd < 0.1:
                monomial = monomial / symbols[0]
            terms.append(chooser.choice(coefficients) * monomial)
        sums.append(sympy.Add(*terms))
    return sums


def test_a_polynomial_s_terms_are_ordered_as_sympy_orders_them():
    from treeringc.backends.shared.plain_printing import ordered_polynomial_terms
    taken = 0
    for expr in random_sums(3000):
        if not expr.is_Add:
            continue
        ordered = ordered_polynomial_terms(expr)
        if ordered is not None:
            taken += 1
            assert ordered == expr.as_ordered_terms(), expr
    assert taken > 1500


@pytest.mark.parametrize("name", ["c_step_program", "cpp_program", "python_program", "casadi"])
def test_polynomials_print_as_sympy_prints_them(name):
    printer = PRINTERS[name]()
    for expr in random_sums(400, seed=7):
        assert printer.doprint(expr) == sympy_text(printer, expr), expr


def test_order_kept_is_decided_by_name():
    q0, q1, q2, q10 = q[:4]
    rc = [sympy.Symbol(f"rc{k}", real=True) for k in range(13)]
    assert order_kept({q0, q10}, {q0: rc[0], q10: rc[1]})          # q0 < q10 and rc0 < rc1
    assert not order_kept({q0, q2}, {q0: rc[2], q2: rc[10]})       # rc10 sorts before rc2
    assert not order_kept({q0}, {q0: sympy.Dummy("d")})


@pytest.mark.parametrize("spec", ["bicycle_random_speed", "pendulum_noisy"])
def test_the_step_and_closure_programs_print_as_sympy_prints_them(spec):
    """The programs the quick paths were written for, in the C step's renaming and the Python spelling."""
    system = build_system(load_spec(str(ROOT / "specs" / "approximate" / f"{spec}.yaml")))
    printer = CStepProgramPrinter()
    lines = c_coefficients.step_program(system, system.computed_atoms, printer, lambda i: f"u{i}")
    expected = sympy_step_program(system, printer)
    assert [line["value"] for line in lines] == expected
    python = ProgramPrinter()
    for _, value in system.closure_program.assignments + system.step_coefficients.assignments:
        assert python.doprint(value) == sympy_text(python, value)


def sympy_step_program(system, printer):
    original = type(printer).doprint_renamed
    type(printer).doprint_renamed = lambda self, expr, renamed: sympy_text(self, expr, renamed)
    try:
        return [line["value"] for line in c_coefficients.step_program(system, system.computed_atoms, printer,
                                                                         lambda i: f"u{i}")]
    finally:
        type(printer).doprint_renamed = original


def test_the_fold_compares_sums_by_their_terms_only_where_they_are_their_values():
    """_terms_decide refuses a group with a 0 coefficient, two terms of one monomial, or a monomial with a sign
    of its own (sin(-x) = -sin(x)) or shared with another power tuple; the bicycle's fold takes the terms path
    and folds what SymPy's comparison folds (its generated files are unchanged)."""
    from treeringc.ir.types import Term
    s = sympy.Symbol("s", real=True)
    monomials = {(1, 0): s, (0, 1): s ** 2, (1, 1): s ** 3, (2, 0): -sympy.sin(s), (0, 2): s}
    decide = fold._terms_decide

    def groups(*members):
        return [{(0,): [Term(c, p, (0,)) for c, p in members]}]

    assert decide(groups((0.5, (1, 0)), (0.25, (0, 1))), monomials.get)
    assert not decide(groups((0.0, (1, 0)), (0.25, (0, 1))), monomials.get)
    assert not decide(groups((0.5, (1, 0)), (0.25, (1, 0))), monomials.get)
    assert not decide(groups((0.5, (2, 0)), (0.25, (0, 1))), monomials.get)
    assert not decide(groups((0.5, (1, 0)), (0.25, (0, 2))), monomials.get)
