"""The C++17 backend: one header-only `NAME.hpp`, templates over the scalar type."""
from __future__ import annotations

import math

from sympy.codegen.cfunctions import log1p
from sympy.printing.cxx import CXX17CodePrinter

from ...ir.types import MomentSystem
from ...options import TARGETS, Options
from ..shared import c_blob, c_family, c_parameters
from ..shared.terms import PairwiseMinMax

TEMPLATE_DIR = "cpp"
TEMPLATES = TARGETS["cpp"]


class CppPrinter(c_family.CFamilyTerms, CXX17CodePrinter):
    """C++17 spelling for a generic `Scalar`: every literal converted explicitly (`Scalar(0.5)`), so float,
    long double and automatic-differentiation types see no mixed arithmetic; integer powers as repeated
    multiplication; cos/sin unqualified after `using std::cos`, so argument-dependent lookup finds the
    overloads of user scalar types."""

    def literal(self, value: float) -> str:
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"a coefficient of the moment system is not finite ({value!r})")
        return f"Scalar({repr(value)})"

    def table_literal(self, value: float) -> str:
        """Tables are arrays of double (a constexpr array cannot hold every Scalar); the loop converts."""
        self.literal(value)   # the same checks
        return repr(float(value))

    def table_coefficient(self, text: str) -> str:
        return f"Scalar({text})"

    def _print_Integer(self, expr):
        return self.literal(float(expr))

    _print_Rational = _print_Integer

    def _unqualified(self, expr):
        return f"{type(expr).__name__}({self._print(expr.args[0])})"

    # found by argument-dependent lookup after `using std::exp` (and cos, sin, expm1, log1p), as the step's cos/sin
    _print_exp = _print_cos = _print_sin = _print_expm1 = _print_log1p = _unqualified

    def function_name(self, kind: str) -> str:
        if kind not in ("cos", "sin"):
            raise ValueError(f"no C++ spelling for {kind!r}")
        return kind


class CppProgramPrinter(c_parameters.ProgramPrinting, CppPrinter):
    """Run-time programs (prepare) over Scalar: math functions unqualified (`using std::exp` brings the standard
    ones, argument-dependent lookup those of automatic-differentiation types), |x| as abs."""

    _ns = ""

    def literal(self, value: float) -> str:
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"a coefficient of the moment system is not finite ({value!r})")
        return f"Work({value!r})"   # the type prepare computes in (long double for built-in types)

    def math_function(self, name: str) -> str:
        return name

    def _print_Abs(self, expr):
        return f"abs({self._print(expr.args[0])})"


class CppStepProgramPrinter(PairwiseMinMax, c_parameters.ProgramPrinting, CppPrinter):
    """The step program of run-time coefficients (computed atoms) over Scalar: every function unqualified, found
    after the using-declarations of c_coefficients.CXX_FUNCTIONS (or by argument-dependent lookup), min and max
    of two arguments at a time, parameters read from the coefficient struct."""

    def math_function(self, name: str) -> str:
        return name

    _print_tan = _print_atan = _print_tanh = _print_log = CppPrinter._unqualified

    def _print_Abs(self, expr):
        return f"abs({self._print(expr.args[0])})"

    def _print_atan2(self, expr):
        return f"atan2({self._print(expr.args[0])}, {self._print(expr.args[1])})"

    def parameter(self, index: int) -> str:
        return f"c->p[{index}]"

    def prepared(self, index: int) -> str:
        """Prepared atom `index` as the step program reads it: from the coefficient struct."""
        return f"c->a{index}"


# the functions a prepare body may call, brought in by using-declarations
PROGRAM_FUNCTIONS = ("abs", "atan", "cos", "exp", "expm1", "log", "pow", "sin", "sqrt")


def context(system: MomentSystem, options: Options = Options()) -> dict:
    printer = CppPrinter()   # the C++ header is generic over the scalar type: options.precision is not read
    data = c_family.context(system, printer, "Scalar", printer.function_name, options, CppStepProgramPrinter(),
                            c_blob.Tables("cpp", system.name))
    data["uses_trig_in_step"] = bool(data["atoms"])
    data["tile_spelling"] = tile_spelling(system.name) if data["table"] else None
    data.update(c_parameters.parameter_data(system, CppProgramPrinter(), "Scalar"))
    data["coeffs_param"] = "const coeffs<Scalar> *c, " if system.parameters else ""
    data["coeffs_arg"] = "c, " if system.parameters else ""
    # log1p (a gamma law's |1 - is|^-k inside cos/sin) only where a program calls it
    uses_log1p = any(value.has(log1p) for program in (system.prepare, system.initial_laws, system.checks)
                     for _, value in program.assignments)
    data["program_functions"] = PROGRAM_FUNCTIONS + (("log1p",) if uses_log1p else ())
    return data


# before a loop over the trajectories of a block: OpenMP's simd where it is on (or clang), else gcc's ivdep
SIMD = "#if defined(__clang__) || defined(_OPENMP)\n#pragma omp simd\n#elif defined(__GNUC__)\n#pragma GCC ivdep\n#endif"


def tile_spelling(name: str) -> dict:
    """How the shared tiled step_batch (shared/c_table_tile.jinja) spells C++: the tables are constexpr arrays
    of namespace detail (coefficients doubles, converted per term), step_tile and weights templates there,
    and a Scalar needs no compound assignment."""
    tables = {"row_order": "kRowOrder", "product_parent": "kProductParent", "product_factor": "kProductFactor",
              "weighted_group": "kWeightedGroup", "weighted_column": "kWeightedColumn", "sum_member": "kSumMember",
              "long_end": "kLongEnd"}
    return {"scalar": "Scalar", "size": "std::size_t",
            "uintptr": "std::uintptr_t", "n_moments": "kNumMoments", "unroll": f"{name.upper()}_TREERINGC_UNROLL_",
            "compound": False, "weights": "detail::weights<Scalar>", "step_tile": "detail::step_tile_<Scalar>",
            "scope": "detail::", "simd": SIMD, **tables}
