"""The Python backend: a standalone numpy module."""
from __future__ import annotations

from sympy.printing.numpy import NumPyPrinter
from sympy.printing.pycode import PythonCodePrinter

from ...ir.types import MomentSystem
from ...options import TARGETS, Options
from ..shared.terms import (TermPrinter, comment_lines, constraint_data, exponential_data, phase_text, program_lines,
                            stamp, sum_lines)

TEMPLATE_DIR = "python"
TEMPLATES = TARGETS["python"]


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


class ScalarPowerPrinter(PythonPrinter):
    """The single-trajectory step's spelling: a power of an atom reads a local that numpy computes once per
    step, because Python's `float ** int` rounds differently from numpy's `power` (which the batched step
    uses) in about 3 % of cases, and those last bits grow along a trajectory."""

    def power(self, base: str, exponent: int) -> str:
        return f"{base}p{exponent}"


class NumPyProgramPrinter(NumPyPrinter):
    """Run-time programs (parameters, which may be arrays): numpy functions as `np.cos`, literals as the
    shortest round-trip repr."""

    def _module_format(self, fqn, register=True):
        if fqn.startswith("numpy."):
            fqn = "np." + fqn[len("numpy."):]
        return super()._module_format(fqn, register)

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Pow(self, expr, rational=False):
        if expr.exp.is_Integer and expr.exp > 0:
            return f"{self.parenthesize(expr.base, 100)}**{int(expr.exp)}"
        if expr.exp.is_Integer:
            return f"1.0/{self.parenthesize(expr.base, 100)}**{-int(expr.exp)}"
        return super()._print_Pow(expr, rational)

    def atom(self, index: int) -> str:
        return f"a{index}"


def context(system: MomentSystem, options: Options = Options(), printer: PythonPrinter = None,
            program_printer: NumPyProgramPrinter = None) -> dict:
    """What the module template reads; `printer` spells the array calls in updates and `program_printer` the
    run-time programs (the JAX backend passes its own of both)."""
    printer = printer or PythonPrinter()
    program_printer = program_printer or NumPyProgramPrinter()
    atoms, scalar_atoms = [], []   # in numpy (batches) and in Python floats (one trajectory)
    for j, atom in enumerate(system.input_atoms):
        if atom.stage == "prepare":
            continue
        if atom.kind == "input":
            value = f"u[..., {atom.phase[0][0]}]"
        else:
            value = (f"{printer.function_name(atom.kind)}("
                     f"{phase_text(atom.phase, atom.offset, printer, lambda i: f'u[..., {i}]', atom.scales, atom.offset_atom)})")
        atoms.append({"name": printer.atom(j), "value": value, "text": atom.text})
        if atom.kind == "input":
            scalar = f"u[{atom.phase[0][0]}]"
        else:
            phase = phase_text(atom.phase, atom.offset, printer, lambda i: f"u[{i}]", atom.scales, atom.offset_atom)
            scalar = f"math.{atom.kind}({phase})"
        scalar_atoms.append({"name": printer.atom(j), "value": scalar, "text": atom.text})
    updates = [{"index": k, "name": system.moments[k], "lines": sum_lines(terms, printer)}
               for k, terms in enumerate(system.updates)]
    atom_powers = sorted({(j, p) for terms in system.updates for t in terms for j, p in enumerate(t.input_powers)
                          if p > 1}) if printer.array_module == "np" else []
    scalar_updates = updates
    if atom_powers:
        scalar_printer = ScalarPowerPrinter()
        scalar_updates = [{"index": k, "name": system.moments[k], "lines": sum_lines(terms, scalar_printer)}
                          for k, terms in enumerate(system.updates)]
    rhs = None
    if system.rhs is not None:
        rhs = [{"index": k, "name": system.moments[k], "lines": sum_lines(terms, printer)}
               for k, terms in enumerate(system.rhs)]
    laws = []
    for law in system.initial_units:
        names = tuple(system.declared_states[i] for i in law.states)
        values = None
        if law.values is not None:
            values = "{" + ", ".join(f"{key!r}: {printer.literal(v)}" for key, v in zip(law.needed, law.values)) + "}"
        gaussian = None
        if law.gaussian is not None:
            mean, cov = law.gaussian
            gaussian = repr((tuple(float(v) for v in mean), tuple(tuple(float(v) for v in row) for row in cov)))
        parametric = None
        if law.outputs:
            parametric = ", ".join(f"{key!r}: {name}" for key, name in zip(law.needed, law.outputs))
        laws.append({"states": repr(names), "name": repr(law.name), "moments": values, "gaussian": gaussian,
                     "parametric": parametric, "text": comment_lines(law.law or "no law", 1000)[0]})
    groups = []
    for g, group in enumerate(system.initial_groups):
        lines = program_lines(group.program, program_printer)
        k = len(group.states)
        groups.append({
            "index": g,
            "states": repr(tuple(system.declared_states[i] for i in group.states)),
            "laws": repr(group.laws),
            "needed": repr(group.needed),
            "means": [f"mean{i}" for i in range(k)],
            "covs": [(f"cov{i}_{j}", i, j) for i in range(k) for j in range(i, k)],
            "assignments": lines,
            "outputs": list(group.program.output_names),
        })

    def rows(factors, records):
        return [repr(tuple((u, records[u].needed[j]) for u, j in row)) for row in factors]


    conversions = {}
    if system.central:
        conversions = {
            "to_raw": [{"index": k, "name": system.raw_moments[k], "lines": sum_lines(terms, printer)}
                       for k, terms in enumerate(system.to_raw)],
            "from_raw": [{"index": k, "name": system.moments[k], "lines": sum_lines(terms, printer)}
                         for k, terms in enumerate(system.from_raw)],
        }
    return {
        "system": system,
        "stamp": stamp(system, options),
        "description": comment_lines(system.description, 96),
        "notes": [line for note in system.notes for line in comment_lines(note, 96)],
        "n_moments": system.n_moments,
        "atoms": atoms,
        "scalar_atoms": scalar_atoms,
        "uses_math": any(atom.kind in ("cos", "sin") for atom in system.input_atoms) or bool(system.exponential),
        "exponential": exponential_data(system, printer),
        "updates": updates,
        "scalar_updates": scalar_updates,
        "atom_powers": [{"name": f"{printer.atom(j)}p{p}", "atom": printer.atom(j), "exponent": p}
                        for j, p in atom_powers],
        "rhs": rhs,
        "moment_rows": [f"{k:4d}  {name}" for k, name in enumerate(system.moments)],
        "law_units": laws,
        "initial_groups": groups,
        "law_rows": rows(system.initial_unit_factors, system.initial_units),
        "group_rows": rows(system.initial_group_factors, system.initial_groups),
        "angles": repr(tuple(s.name for s in system.initial_states if s.is_angle)),
        "conversions": conversions,
        "orders": repr(tuple(sum(e) for e in system.exponents)),
        "constraints": constraint_data(system, printer),
        **_parameter_context(system, program_printer),
    }


def _parameter_context(system: MomentSystem, program_printer) -> dict:
    """What the templates need for run-time parameters (nothing of it is used when there are none)."""
    prepared = system.prepared_atoms
    return {
        "parameters": [{"name": p.name, "default": repr(p.default), "local": system.parameter_local(i),
                        "description": comment_lines(p.description, 90)}
                       for i, p in enumerate(system.parameters)],
        "checks": program_lines(system.checks, program_printer),
        "parameter_checks": [{"name": c.name, "relation": c.relation,
                              "parameter": system.parameters[c.parameter].name,
                              "message": c.message} for c in system.parameter_checks],
        "prepare": program_lines(system.prepare, program_printer),
        "prepared": [{"name": f"a{j}", "text": system.input_atoms[j].text,
                      "parameter": system.input_atoms[j].parameters[0] if system.input_atoms[j].parameters
                      else system.parameters[0].name}
                     for j in prepared] if system.parameters else [],
        "initial_laws": program_lines(system.initial_laws, program_printer),
        "has_parametric_laws": any(s.law_outputs for s in system.initial_states),
    }
