"""The last check of an IR before any backend prints it: every number is a finite double, and the run-time
programs give finite values at the parameters' defaults.

Takes the spec and its `MomentSystem`; gives nothing, or raises a `SpecError` at the part of the spec that made
the number (the initial laws for an initial moment, `time.dt` for an exact step, the parameters for a program
at their defaults), naming the quantity. Without it an overflow (a start at 1e155 with x^4 in the basis, an
exact step exp(5 * 100)) would reach the printers, which spell inf in no language, and a parameter default
that divides by zero would compile into a module that fails at its own defaults.
"""
from __future__ import annotations

import math
from typing import Iterable, Optional

import mpmath
import sympy

from ..errors import Location, SpecError
from ..frontend.spec import Spec
from .runtime import RuntimeProgram
from .types import MomentSystem

DOUBLE_MAX = mpmath.mpf(1.7976931348623157e308)


def check_finite(spec: Spec, system: MomentSystem) -> None:
    step_location, step_what = _step_origin(spec)
    for k, terms in enumerate(system.updates):
        for term in terms:
            if not math.isfinite(term.coefficient):
                raise SpecError(step_location, f"a coefficient of the update of {system.moments[k]} is "
                                f"{term.coefficient}, outside the range of a double", step_what)
    for k, terms in enumerate(system.rhs or ()):
        for term in terms:
            if not math.isfinite(term.coefficient):
                raise SpecError(step_location, f"a coefficient of d/dt {system.moments[k]} is not a finite "
                                "double", step_what)
    for name, value in system.disturbance_moments:
        if not math.isfinite(value):
            raise SpecError(_first_location(spec.disturbances, spec), f"the disturbance moment {name} is {value}, "
                            "outside the range of a double")
    if system.initial_default is not None:
        for name, value in zip(system.moments, system.initial_default):
            if not math.isfinite(value):
                raise SpecError(_first_location([(None, g) for g in spec.initial_groups] + list(spec.initial), spec),
                                f"the initial moment {name} under the spec's "
                                f"initial laws is {value}, outside the range of a double",
                                "a start far from the origin overflows in its higher moments: move the origin, "
                                "or lower the moments' order")
    if spec.parameters:
        defaults = {p.symbol: p.default for p in spec.parameters}
        for label, program in (("parameter check", system.checks), ("coefficient", system.prepare),
                               ("initial-law moment", system.initial_laws)):
            _check_program(program, defaults, spec, label)


def _step_origin(spec: Spec):
    if spec.time is not None and spec.time.discretise == "exact":
        return spec.time.location, (f"the exact step over dt = {spec.time.dt} grows past a double: shorten dt "
                                    "(the step's terms grow like exp(rate * dt))")
    first = spec.states[0]
    return first.update.location, None


def _first_location(laws, spec: Spec) -> Location:
    located = [law.location for _, law in laws if getattr(law, "location", None) is not None]
    return located[0] if located else spec.states[0].name_location


def _check_program(program: RuntimeProgram, defaults, spec: Spec, label: str) -> None:
    """Every output of `program`, at the parameters' defaults, is a finite double."""
    if not program:
        return
    by_local = dict(zip(program.inputs, spec.parameters))
    names = {sympy.Symbol(local, real=True): sympy.Symbol(p.name) for local, p in by_local.items()}
    values = {sympy.Symbol(local, real=True): defaults[p.symbol] for local, p in by_local.items()}
    written = dict(names)       # each assignment over the parameters' names, for the message
    for name, expr in program.assignments:
        symbol = sympy.Symbol(name, real=True)
        written[symbol] = expr.xreplace(written)
        value = _value(expr.xreplace(values))
        values[symbol] = sympy.Float(value, 30) if value is not None else sympy.nan
        if name in program.output_names and (value is None or not abs(value) <= DOUBLE_MAX):
            shown = "not a number" if value is None else mpmath.nstr(value, 5)
            used = [p for local, p in by_local.items() if p.name in {s.name for s in written[symbol].free_symbols}]
            where = (used or spec.parameters)[0].location
            defaults_text = ", ".join(f"{p.name} = {float(p.default):g}" for p in used or spec.parameters)
            raise SpecError(where, f"at the parameters' defaults ({defaults_text}) the run-time {label} "
                            f"{_readable(written[symbol])} is {shown}, outside the range of a double",
                            "give defaults at which the model is defined (a rate not 0, a gain whose powers "
                            "stay below 1.8e308)")


def _value(expr: sympy.Expr) -> Optional[mpmath.mpf]:
    try:
        value = sympy.N(expr, 30)
    except (ZeroDivisionError, ValueError, TypeError):
        return None
    if value.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo) or not value.is_real or value.free_symbols:
        return None
    return mpmath.mpf(sympy.Float(value, 30)._mpf_)


def _readable(expr: sympy.Expr) -> str:
    return str(expr).replace("**", "^")
