"""The CasADi backend: one module NAME_casadi.py whose functions build CasADi expressions and `casadi.Function`s
(SX or MX alike), for nonlinear programs (casadi.Opti, nlpsol('ipopt')) and CasADi's own C code generation.

Takes a MomentSystem and the Options; gives the dict casadi/module.py.jinja renders: the Python family's context
(shared/python_family.py: the same update sums, constraint and start programs) spelled by `CasadiPrinter`
(`ca.cos`, `ca.fmin`, `ca.if_else`, scalar entries `u[1]` instead of numpy's `u[..., 1]`). treeringc never imports
casadi: the generated module does. A spec whose step CasADi cannot express as one symbolic expression is refused
here, at compile time (`unsupported`).
"""
from __future__ import annotations

from ...errors import Location, SpecError
from ...ir.types import MomentSystem
from ...options import STAMP_TAGS, TARGETS, Options
from ..shared.python_family import ArrayLibrary, PythonPrinter, constraint_exports, step_atoms
from ..shared.python_family import context as family_context
from ..shared.terms import PairwiseMinMax, closure_label

TEMPLATE_DIR = "casadi"
TEMPLATES = TARGETS["casadi"]
# shared/python_risk4.jinja's array operations over CasADi scalars: the module's own _sqrt, _cbrt, _arccos,
# _clip, _isfinite, _isnan (numpy's values, derivatives finite everywhere); truth values (0 or 1) are combined
# arithmetically, since SX and MX have no `|` or `&` (if_else reads any non-zero as true)
RISK4_SPELLING = {"where": "ca.if_else", "abs": "ca.fabs", "sqrt": "_sqrt", "maximum": "ca.fmax", "minimum": "ca.fmin",
                  "clip": "_clip", "isnan": "_isnan", "isfinite": "_isfinite", "arccos": "_arccos", "cbrt": "_cbrt",
                  "cos": "ca.cos", "either": " + ", "both": " * "}


class CasadiPrinter(PairwiseMinMax, PythonPrinter):
    """Updates and run-time programs over CasADi scalars (SX, MX or DM): every function from the `ca` namespace,
    branches as `ca.if_else` (a symbolic condition has no Python truth value), |x| as `ca.fabs`."""

    array_module = "ca"
    min_function = "ca.fmin"
    max_function = "ca.fmax"

    def _module_format(self, fqn, register=True):
        # PythonCodePrinter spells math.exp, math.expm1, math.atan2, math.sqrt ...: CasADi has each under its name
        if fqn.startswith("math."):
            fqn = "ca." + fqn[len("math."):]
        return super()._module_format(fqn, register)

    def _print_Abs(self, expr):
        return f"ca.fabs({self._print(expr.args[0])})"

    def _print_sign(self, expr):
        return f"ca.sign({self._print(expr.args[0])})"

    def _print_sinc(self, expr):
        # sin(x)/x with its limit 1 at 0; the divisor is made safe so the untaken branch is finite too
        x = self._print(expr.args[0])
        return f"ca.if_else({x} == 0, 1.0, ca.sin({x}) / ca.if_else({x} == 0, 1.0, {x}))"

    def _print_Piecewise(self, expr):
        text = None
        for value, condition in reversed(expr.args):
            if text is None:
                text = self._print(value)   # the last branch is the `otherwise` (SymPy's condition True)
                continue
            text = f"ca.if_else({self._print(condition)}, {self._print(value)}, {text})"
        return text

    def _print_Exp1(self, expr):
        return self.literal(2.718281828459045)

    def _print_Pi(self, expr):
        return self.literal(3.141592653589793)


def library() -> ArrayLibrary:
    """CasADi: no batch axes and no fast path; parameters are one column `p` (or a mapping), checked where they
    are numbers. The step is a graph built once from SX symbols (its size is CasADi's concern, not a compile
    time of ours): always written out, whatever --step-style says."""
    printer = CasadiPrinter()
    return ArrayLibrary(printer=printer, program_printer=printer, stamp_tag=STAMP_TAGS["casadi"],
                        scalar_fast_path=False, tables_check_params=False, array_type="ca.GenericMatrixCommon",
                        file_name=TEMPLATES[0][1], cancellation_warning=False, table_above=0,
                        writes_tables_file=False, step_style="straight")


def unsupported(system: MomentSystem) -> None:
    """Refuse, at compile time, what the CasADi target cannot express, saying which feature and why, at the spec
    key that asked for it (the run-time exponential's `discretise: exact`, which the IR keeps as its origin)."""
    if system.exponential is not None:
        bound = system.exponential.norm_bound
        inputs = any(any(powers) for powers, _, _ in bound) or not any(prepared for _, prepared, _ in bound)
        what, whose = ("inputs", "the inputs'") if inputs else ("parameters", "the parameters'")
        raise SpecError(
            system.exponential.origin or Location(system.source_name, 1, 1),
            f"--lang casadi cannot express this spec's step: with `discretise: exact` and {what} inside the moment "
            "ODE's matrix, the step is a matrix exponential taken at run time with a number of Taylor substeps "
            f"that depends on {whose} size, which is no fixed symbolic expression",
            hint=f"use --lang python, c, cpp or jax for this spec, or `discretise: euler-maruyama`, or make the "
                 f"{what} enter the drift additively only (the exponential is then taken at compile time)")


def context(system: MomentSystem, options: Options = Options()) -> dict:
    """What casadi/module.py.jinja reads: the Python family's context with CasADi's spelling of the atoms."""
    unsupported(system)
    casadi = library()
    data = family_context(system, options, casadi)
    data["atoms"] = step_atoms(system, casadi, "u[{}]", casadi.printer.function_name)
    data["n_inputs"] = len(system.inputs)
    data["n_parameters"] = len(system.parameters)
    data["casadi_exports"] = _exports(system)
    data["risk4_spelling"] = RISK4_SPELLING
    if data["closure"] is not None:     # symbolic values cannot be checked here: say where they can be
        paragraph, rows = closure_label(system.closure, "    ", "symbolic trajectories cannot be checked; give "
                                        "numeric ones to the numpy module's check_closure, which raises where a "
                                        "variance turns negative or a moment is not finite (CLOSURE lists them)")
        data["closure"] = dict(data["closure"], paragraph=paragraph, rows=rows)
    return data


def _exports(system: MomentSystem) -> list:
    """`__all__` of the CasADi module."""
    names = ["COORDINATES", "STATES", "INPUTS", "DECLARED_STATES", "MOMENTS", "INDEX", "N_MOMENTS", "N_INPUTS",
             "N_PARAMETERS"]
    names += ["RAW_MOMENTS"] if system.central else []
    names += ["CLOSURE"] if system.approximate else []
    names += ["DISTURBANCE_MOMENTS"] if system.disturbance_moments else []
    names += ["PARAMETERS", "DEFAULT_PARAMETERS", "parameter_vector"] if system.parameters else []
    names += ["DT"] if system.time_step is not None else []
    names += ["step_function", "step", "propagate_function", "propagate"]
    names += ["rhs"] if system.rhs is not None else []
    names += ["initial_moments", "initial_moments_gaussian"]
    names += ["MEAN_VARIABLES", "mean"] if system.mean_vars else []
    names += ["COVARIANCE_VARIABLES", "covariance", "halfspace_risk"] if system.covariance_vars else []
    names += ["to_raw", "from_raw"] if system.central else []
    return names + constraint_exports(system)
