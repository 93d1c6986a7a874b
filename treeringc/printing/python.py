"""The Python backend: a standalone numpy module."""
from __future__ import annotations

from sympy.printing.pycode import PythonCodePrinter

from ..ir import MomentSystem
from . import TermPrinter, comment_lines, phase_text, stamp, sum_lines
from .closed_forms import program_lines

TEMPLATE_DIR = "python"
TEMPLATES = (("module.py.jinja", "{name}.py"),)


class PythonPrinter(PythonCodePrinter, TermPrinter):
    """Literals print as the shortest round-trip repr; integer powers as `**`."""

    def literal(self, value: float) -> str:
        return repr(float(value))

    def _print_Float(self, expr):
        return self.literal(float(expr))

    def _print_Pow(self, expr, rational=False):
        if expr.exp.is_Integer and expr.exp > 0:
            return f"{self.parenthesize(expr.base, 100)}**{int(expr.exp)}"
        return super()._print_Pow(expr, rational)

    def _print_Rational(self, expr):
        return self.literal(float(expr))

    def _print_Integer(self, expr):
        return self.literal(float(expr))

    def _numpy_call(self, expr):
        return f"np.{type(expr).__name__}({self._print(expr.args[0])})"

    _print_exp = _print_cos = _print_sin = _numpy_call

    def power(self, base: str, exponent: int) -> str:
        return f"{base}**{exponent}"

    def moment(self, index: int) -> str:
        return f"m{index}"

    def atom(self, index: int) -> str:
        return f"a{index}"


def context(system: MomentSystem, precision: str = "double") -> dict:
    del precision  # Python computes in float64
    printer = PythonPrinter()
    atoms = []
    for j, atom in enumerate(system.input_atoms):
        if atom.kind == "input":
            value = f"u[..., {atom.phase[0][0]}]"
        else:
            value = f"np.{atom.kind}({phase_text(atom.phase, atom.offset, printer, lambda i: f'u[..., {i}]')})"
        atoms.append({"name": printer.atom(j), "value": value, "text": atom.text})
    updates = [{"index": k, "name": system.moments[k], "lines": sum_lines(terms, printer)}
               for k, terms in enumerate(system.updates)]
    laws = []
    for law in system.initial_laws:
        names = tuple(system.declared_states[i] for i in law.states)
        values = None
        if law.values is not None:
            values = "{" + ", ".join(f"{key!r}: {printer.literal(v)}" for key, v in zip(law.needed, law.values)) + "}"
        gaussian = None
        if law.gaussian is not None:
            mean, cov = law.gaussian
            gaussian = repr((tuple(float(v) for v in mean), tuple(tuple(float(v) for v in row) for row in cov)))
        laws.append({"states": repr(names), "name": repr(law.name), "moments": values, "gaussian": gaussian,
                     "text": comment_lines(law.law or "no law", 1000)[0]})
    groups = []
    for g, group in enumerate(system.initial_groups):
        assignments, outputs = program_lines(group.closed_forms, printer)
        k = len(group.states)
        groups.append({
            "index": g,
            "states": repr(tuple(system.declared_states[i] for i in group.states)),
            "laws": repr(group.laws),
            "needed": repr(group.needed),
            "means": [f"mean{i}" for i in range(k)],
            "covs": [(f"cov{i}_{j}", i, j) for i in range(k) for j in range(i, k)],
            "assignments": assignments,
            "outputs": outputs,
        })

    def rows(factors, records):
        return [repr(tuple((u, records[u].needed[j]) for u, j in row)) for row in factors]

    return {
        "system": system,
        "stamp": stamp(system),
        # the description lands in the module docstring, where a backslash would start an escape
        "description": [line.replace("\\", "\\\\") for line in comment_lines(system.description, 96)],
        "n_moments": system.n_moments,
        "atoms": atoms,
        "updates": updates,
        "moment_rows": [f"{k:4d}  {name}" for k, name in enumerate(system.moments)],
        "initial_laws": laws,
        "initial_groups": groups,
        "law_rows": rows(system.initial_law_factors, system.initial_laws),
        "group_rows": rows(system.initial_group_factors, system.initial_groups),
        "angles": repr(tuple(s.name for s in system.initial_states if s.is_angle)),
    }
