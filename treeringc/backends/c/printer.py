"""The C99 backend: `NAME.h` (declarations) and `NAME.c` (definitions), in double or float."""
from __future__ import annotations

import math
import struct

import sympy
from sympy.codegen.ast import float32, float64, float80, real
from sympy.printing.c import C99CodePrinter

from ...ir.types import MomentSystem
from ...options import TARGETS, Options
from ..shared import c_blob, c_family, c_parameters

TEMPLATE_DIR = "c"
TEMPLATES = TARGETS["c"]


FLOAT32_MAX = struct.unpack("<f", b"\xff\xff\x7f\x7f")[0]


def to_float32(value: float) -> float:
    """`value` rounded to the nearest float32 (ties to even, as a C cast), back as a Python float; struct
    does this without numpy, which the compiler otherwise does not need."""
    try:
        return struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:   # beyond float32 range: a C cast gives infinity
        return math.copysign(math.inf, value)


def shortest_float32(value: float) -> str:
    """The shortest decimal that rounds to the same float32 as `value`."""
    target = to_float32(value)
    for digits in range(1, 10):
        text = f"{target:.{digits}g}"
        if to_float32(float(text)) == target:
            return text
    return f"{target:.9g}"


def _c_number(text: str) -> str:
    """A decimal text made a C floating literal (never an integer literal)."""
    return text if "." in text or "e" in text else text + ".0"


class CPrinter(c_family.CFamilyTerms, C99CodePrinter):
    """C99 spelling: shortest round-trip literals (with an `f` suffix for float), integer powers as repeated
    multiplication (never pow), and the math functions of the chosen precision (cos or cosf)."""

    def __init__(self, precision: str = "double", settings=None):
        settings = dict(settings or {})
        settings.setdefault("type_aliases", {real: float32 if precision == "float" else float64})
        super().__init__(settings)
        self.precision = precision

    def literal(self, value: float) -> str:
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"a coefficient of the moment system is not finite ({value!r})")
        if self.precision == "float":
            if abs(value) > FLOAT32_MAX:
                raise ValueError(f"a coefficient of the moment system ({value!r}) overflows float")
            return _c_number(shortest_float32(value)) + "f"
        return _c_number(repr(value))

    def function_name(self, kind: str) -> str:
        """cos/sin (or cosf/sinf) as SymPy's C99 printer spells them for this precision."""
        call = self._print(getattr(sympy, kind)(sympy.Symbol("x")))
        return call[:call.index("(")]


class CProgramPrinter(c_parameters.ProgramPrinting, CPrinter):
    """Run-time programs (NAME_prepare) in C, computed in long double whatever the precision of the step:
    the coefficients are then rounded once to the step's type, correctly rounded but for about one in a
    thousand (where long double is wider than double, as with gcc and clang on x86), which keeps a
    parameterised propagator within rounding of the folded one over long horizons. Functions with the `l`
    suffix (expl, expm1l), literals with `L` (0.1L) and irrational constants to 21 digits."""

    def __init__(self):
        super().__init__("double", {"type_aliases": {real: float80}})

    def literal(self, value: float) -> str:
        return super().literal(value) + "L"

    def _print_Float(self, expr):
        digits = sympy.Float(expr, 21)
        text = f"{digits:.21e}" if digits != 0 else "0.0"
        return (text if "." in text or "e" in text else text + ".0") + "L"

    def math_function(self, name: str) -> str:
        return name + "l"


class CStepProgramPrinter(c_parameters.ProgramPrinting, CPrinter):
    """The step program of run-time coefficients (computed atoms) in C, in the step's precision: the math
    functions of that precision (tanf for float), parameters read from the coefficient struct."""

    def math_function(self, name: str) -> str:
        return name + ("f" if self.precision == "float" else "")

    def parameter(self, index: int) -> str:
        # the struct holds doubles: a float step converts once, so no expression mixes the two
        return f"(float)c->p[{index}]" if self.precision == "float" else f"c->p[{index}]"

    def prepared(self, index: int) -> str:
        """Prepared atom `index` as the step program reads it: from the coefficient struct."""
        return f"(float)c->a{index}" if self.precision == "float" else f"c->a{index}"


def context(system: MomentSystem, options: Options = Options()) -> dict:
    printer = CPrinter(options.precision)
    scalar = "float" if options.precision == "float" else "double"
    data = c_family.context(system, printer, scalar, printer.function_name, options,
                            CStepProgramPrinter(options.precision), c_blob.Tables("c", system.name, scalar))
    data["header_name"] = f"{system.name}.h"
    data["tile_spelling"] = tile_spelling(system.name, scalar) if data["table"] else None
    data.update(c_parameters.parameter_data(system, CProgramPrinter(), "long double"))
    data["coeffs_param"] = f"const {system.name}_coeffs *c, " if system.parameters else ""
    data["coeffs_arg"] = "c, " if system.parameters else ""
    data["uses_math"] = data["uses_math"] or bool(system.parameters)
    # a correlation within rounding of +-1 (cov^2 <= var var (1 + 32 eps)) is a perfect one
    data["gaussian_tolerance"] = printer.literal(1.0 + 32 * (2.0 ** -23 if options.precision == "float" else 2.0 ** -52))
    data.update(erfc=printer.function_name("erfc"), sqrt=printer.function_name("sqrt"),
                c_half=printer.literal(0.5), c_two=printer.literal(2.0), c_third=printer.literal(1.0 / 3.0),
                # the slack rounding leaves the order-4 bounds' consistency tests (relative): the moments come
                # in the step's precision
                risk4_tolerance="3e-4" if options.precision == "float" else "1e-8")
    return data


def tile_spelling(name: str, scalar: str) -> dict:
    """How the shared tiled step_batch (shared/c_table_tile.jinja) spells C: the tables and functions are
    file-static with the system's name as prefix, the coefficients in the step's precision."""
    tables = ("row_order", "product_parent", "product_factor", "weighted_group", "weighted_column", "sum_member",
              "long_end", "weights", "step_tile")   # the coefficients, columns and groups: table["arrays"]
    return {"scalar": scalar, "size": "size_t",
            "uintptr": "uintptr_t", "n_moments": f"{name.upper()}_N_MOMENTS", "unroll": f"{name.upper()}_UNROLL_",
            "compound": True, "scope": "", "simd": "#pragma omp simd", **{t: f"{name}_{t}_" for t in tables}}
