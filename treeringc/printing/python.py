"""The Python backend: a standalone numpy module."""
from __future__ import annotations

from sympy.printing.pycode import PythonCodePrinter

from ..ir import MomentSystem
from . import TermPrinter, comment_lines, phase_text, stamp, sum_lines

TEMPLATE_DIR = "python"
TEMPLATES = (("module.py.jinja", "{name}.py"),)


class PythonPrinter(PythonCodePrinter, TermPrinter):
    """Literals print as the shortest round-trip repr; integer powers as `**`; array functions as `np.cos`."""

    array_module = "np"    # the name the generated module imports its array library as

    def literal(self, value: float) -> str:
        return repr(float(value))

    def _print_Float(self, expr):
        return self.literal(float(expr))

    def _print_Pow(self, expr, rational=False):
        if expr.exp.is_Integer and expr.exp > 0:
            return f"{self.parenthesize(expr.base, 100)}**{int(expr.exp)}"
        return super()._print_Pow(expr, rational)

    def power(self, base: str, exponent: int) -> str:
        return f"{base}**{exponent}"

    def moment(self, index: int) -> str:
        return f"m{index}"

    def atom(self, index: int) -> str:
        return f"a{index}"

    def function_name(self, kind: str) -> str:
        return f"{self.array_module}.{kind}"


def _key(needed) -> str:
    return repr(needed[0]) if len(needed) == 1 else repr(tuple(needed))


def context(system: MomentSystem, precision: str = "double", printer: PythonPrinter = None) -> dict:
    """What the module template reads; `printer` spells the array calls (the JAX backend passes its own)."""
    del precision  # Python computes in float64
    printer = printer or PythonPrinter()
    atoms = []
    for j, atom in enumerate(system.input_atoms):
        if atom.kind == "input":
            value = f"u[..., {atom.phase[0][0]}]"
        else:
            value = f"{printer.function_name(atom.kind)}({phase_text(atom.phase, atom.offset, printer, lambda i: f'u[..., {i}]')})"
        atoms.append({"name": printer.atom(j), "value": value, "text": atom.text})
    updates = [{"index": k, "name": system.moments[k], "lines": sum_lines(terms, printer)}
               for k, terms in enumerate(system.updates)]
    states = []
    for s in system.initial_states:
        law = None
        if s.law_values is not None:
            law = ", ".join(f"{_key(key)}: {printer.literal(v)}" for key, v in zip(s.needed, s.law_values))
        states.append({"name": s.name, "is_angle": s.is_angle, "law": law, "law_text": s.law,
                       "needed": ", ".join(_key(k) for k in s.needed) + ("," if len(s.needed) == 1 else "")})
    initial = []
    for k, factors in enumerate(system.initial_factors):
        parts = [f"f{i}[{_key(system.initial_states[i].needed[j])}]" for i, j in factors]
        initial.append(" * ".join(parts) if parts else "1.0")
    return {
        "system": system,
        "stamp": stamp(system),
        # the description lands in the module docstring, where a backslash would start an escape
        "description": [line.replace("\\", "\\\\") for line in comment_lines(system.description, 96)],
        "n_moments": system.n_moments,
        "atoms": atoms,
        "updates": updates,
        "moment_rows": [f"{k:4d}  {name}" for k, name in enumerate(system.moments)],
        "initial_states": states,
        "initial": initial,
        "used_states": sorted({i for factors in system.initial_factors for i, _ in factors}),
    }
