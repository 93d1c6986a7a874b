"""The Python family (numpy and JAX modules): term printers and the one context both module templates read.

Takes a MomentSystem, the Options and an `ArrayLibrary` (what the target's array library changes: its
printers, whether the module has a single-trajectory fast path on Python floats, where parameters are
checked); gives the dict shared/python_module.jinja and its entry templates (python/, jax/) render.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

from sympy.printing.numpy import NumPyPrinter
from sympy.printing.pycode import PythonCodePrinter

from ...ir.types import MomentSystem, raised_atoms
from ...options import Options
from . import python_program, python_table
from ..stamps import GeneratedFile
from .plain_printing import PlainProducts, RenamedSymbols
from .terms import (TermPrinter, closure_label, closure_lines, comment_lines, constraint_data, exponential_data, phase_text,
                    program_lines, stamp, sum_lines)


class PythonPrinter(PlainProducts, RenamedSymbols, PythonCodePrinter, TermPrinter):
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


class ProgramPrinter(PlainProducts, RenamedSymbols, NumPyPrinter):
    """Run-time programs (parameters, which may be arrays): numpy's functions under the module's name for
    its array library (`np.cos`, `jnp.cos`), literals as the shortest round-trip repr."""

    array_module = "np"

    def _module_format(self, fqn, register=True):
        if fqn.startswith("numpy."):
            fqn = f"{self.array_module}." + fqn[len("numpy."):]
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


@dataclass(frozen=True)
class ArrayLibrary:
    """What a Python-family target's array library changes in the context. `scalar_fast_path`: the module
    steps one trajectory on Python floats (numpy), so powers of atoms there are rounded as numpy rounds them.
    `tables_check_params`: `_law_tables` takes `params` and checks them itself (numpy); otherwise it takes
    values its callers checked (JAX checks outside the trace). `array_type`: what the public functions return
    (their type hints). `file_name`: the module's file name (options.TARGETS), whose stem the docstring's
    example imports. `cancellation_warning`: the raw covariance warns when it cancels digits (numpy; JAX
    runs traced and cannot), which makes CANCELLATION_LIMIT public. `table_above`: functions of more terms
    than this are printed as data (python_table; `--step-style auto`). `propagate_checks_closure`: an
    approximate system's `propagate` raises where the closure broke down (numpy; JAX's is traced, so the
    caller calls check_closure on the result). `program_above`: a step program (run-time coefficients) of more
    operations than this is printed as data (python_program; None: always straight-line code).
    `writes_tables_file`: the module's table arrays may go into a file beside it (Options.tables_file; False
    for CasADi, which prints no tables: options.TABLES_FILE_TARGETS names the targets that do).
    `rate_takes_prepared`: an RK4 step's `_rate` takes the prepared coefficients even without parameters
    (`()`: JAX, whose traced `_advance` always passes them; `rk4_calls`). `step_style`: the style the target
    always prints, whatever `--step-style` says (CasADi: "straight"); the stamp still names the options given,
    which is what the up-to-date check computes."""

    printer: PythonPrinter
    program_printer: ProgramPrinter
    stamp_tag: Optional[str]
    scalar_fast_path: bool
    tables_check_params: bool
    array_type: str
    file_name: str
    cancellation_warning: bool
    table_above: int
    propagate_checks_closure: bool = False
    program_above: Optional[int] = None
    writes_tables_file: bool = True
    rate_takes_prepared: bool = False
    step_style: Optional[str] = None


def _placed(tables: dict, program, module_file: str, mode: str):
    """The tables and the step program with their arrays placed in the module's tables file, and that file,
    as `mode` (Options.tables_file) says: "auto" when they are large enough (python_table.with_tables_file),
    "always" whatever their size (a file of no arrays when there are none), "never" unchanged and None."""
    if mode == "never":
        return tables, program, None
    keys = [key for key, table in tables.items() if table is not None]
    constants = [tables[key] for key in keys] + ([program] if program is not None else [])
    placed, data_file = python_table.with_tables_file(
        constants, module_file, python_table.EVERY_SIZE if mode == "always" else None)
    return ({**tables, **dict(zip(keys, placed))}, placed[len(keys)] if program is not None else None, data_file)


def context(system: MomentSystem, options: Options, library: ArrayLibrary) -> dict:
    """What the module templates read; `library.printer` spells the array calls in updates and
    `library.program_printer` the run-time programs."""
    stamped = options
    if library.step_style is not None:
        options = replace(options, step_style=library.step_style)
    printer = library.printer
    program = None if library.program_above is None else python_program.data_form(
        system.step_coefficients, options.step_style, library.program_above, library.program_printer)
    # in arrays (batches) and in Python floats (one trajectory): the step program first, then the atoms
    # (the step program's text is the same in both: printed once, a folded step's program is ~1000 lines)
    printed = program_lines(system.step_coefficients, library.program_printer)
    atoms = step_atoms(system, library, "u[..., {}]", printer.function_name, program, printed)
    scalar_atoms = step_atoms(system, library, "u[{}]", lambda kind: f"math.{kind}", printed=printed)
    as_text = factor_rows_as_text(system)
    # a function printed as data (python_table) has no straight-line columns
    # (a closure program's derived moments are read by the straight-line step alone, and a prepared flow's
    # substep matrix by the straight-line A m, on the columns of the identity)
    prepared_flow = system.exponential is not None and system.exponential.stage == "prepare"
    tables = python_table.tables(system, "straight" if system.closure_program or prepared_flow
                                 else options.step_style, library.table_above, printer.atom)
    if program is not None and tables["step"] is not None and system.exponential is None:
        argument = python_program.atom_rows(tables["step"].atom_indices, system, program, printer.atom)
        tables["step"] = replace(tables["step"], argument=argument)
        atoms = _read_by_table(atoms, system, tables["step"].atom_indices, printer)
    module_file = library.file_name.format(name=system.name)
    tables, program, data_file = _placed(tables, program, module_file,
                                         options.tables_file if library.writes_tables_file else "never")
    updates = [] if tables["step"] else _columns(system.moments, system.updates, printer)
    exponential = exponential_data(system, printer)
    atom_powers = raised_atoms(t for terms in system.updates for t in terms) \
        if library.scalar_fast_path and not tables["step"] else []
    scalar_updates = _columns(system.moments, system.updates, ScalarPowerPrinter()) if atom_powers else updates
    conversions = {}
    if system.central:
        conversions = {"to_raw": [] if tables["to_raw"] else _columns(system.raw_moments, system.to_raw, printer),
                       "from_raw": [] if tables["from_raw"] else _columns(system.moments, system.from_raw, printer)}
    return {
        "system": system,
        "stamp": stamp(system, stamped, tag=library.stamp_tag),
        "description": comment_lines(system.description, 96),
        "notes": [line for note in system.notes for line in comment_lines(note, 96)],
        "closure": _closure_data(system, library.propagate_checks_closure),
        "n_moments": system.n_moments,
        "array_module": printer.array_module,
        "atoms": atoms,
        "scalar_atoms": scalar_atoms,
        "uses_math": any(atom.kind in ("cos", "sin") for atom in system.input_atoms) or bool(system.exponential),
        "exponential": exponential,
        # a prepared flow's one-trajectory step, Phi m + G c over the entries that can be non-zero
        "flow_rows": [{"name": system.moments[row["index"]],
                       "terms": [f"phi[{slot}] * m{j}" for slot, j in row["flow"]]
                       + [f"gain[{slot}]" + ("" if k is None else f" * b[{k}]") for slot, k in row["gain"]]}
                      for row in (exponential or {}).get("flow_rows", [])],
        # an approximate closure of an SDE: the straight-line "step" is dm/dt (`_rate`), integrated by RK4
        "integrator": system.integrator,
        "rate": {"step": "_rate", "one": "_rate_one"} if system.integrator else {"step": "step", "one": "_step_one"},
        "rk4_calls": rk4_calls(system, library.rate_takes_prepared) if system.integrator else None,
        # the run-time exponential's atoms: the step atoms, then the prepared atoms (parameters inside A)
        "flow_prepared": [{"name": printer.atom(j)} for j in system.prepared_atoms] if system.exponential else [],
        "updates": updates,
        # a log-normal closure's derived moments, computed from the unpacked moments before the updates
        "closure_locals": [{"name": n, "value": v} for n, v in closure_lines(system, library.program_printer,
                                                                              printer.moment)],
        "scalar_updates": scalar_updates,
        "computed_atoms": bool(system.computed_atoms),
        "atom_powers": [{"name": f"{printer.atom(j)}p{p}", "atom": printer.atom(j), "exponent": p}
                        for j, p in atom_powers],
        # a tabled rhs keeps the IR's rows here, so that `{% if rhs %}` still writes the function
        "rhs": _columns(system.moments, system.rhs, printer) if system.rhs is not None and not tables["rhs"]
        else system.rhs,
        "tables": tables,
        "table_constants": [t for t in tables.values() if t is not None],
        "program_table": program,
        # (a tables file of no arrays, --tables-file always, is checked without them: shared/python_module.jinja)
        "data_tables": program is not None or any(t is not None for t in tables.values()),
        # the tables file beside the module (backends/tables_file.py) or None: its arrays are read from there
        "tables_file": data_file,
        "data_files": (GeneratedFile(data_file.name, data_file.data),) if data_file else (),
        "moment_rows": [f"{k:4d}  {name}" for k, name in enumerate(system.moments)],
        "law_units": _law_units(system, printer),
        "initial_groups": _initial_groups(system, library.program_printer),
        "factor_text": as_text,
        "law_rows": _factor_rows(system.initial_unit_factors, system.initial_units, as_text),
        "group_rows": _factor_rows(system.initial_group_factors, system.initial_groups, as_text),
        "angles": repr(tuple(s.name for s in system.initial_states if s.is_angle)),
        "conversions": conversions,
        "orders": repr(tuple(sum(e) for e in system.exponents)),
        "constraints": constraint_data(system, printer),
        "risk4": any(c.order == 4 for c in system.constraints),
        "risk4_spelling": risk4_spelling(printer.array_module),
        "array_type": library.array_type,
        "module_name": library.file_name.format(name=system.name).rsplit(".", 1)[0],
        "example_start": _example_start(system),
        "exports": _exports(system, library),
        **_parameter_context(system, library),
    }


def rk4_calls(system: MomentSystem, rate_takes_prepared: bool) -> dict:
    """The arguments of an RK4 step's calls (MomentSystem.integrator), which depend on whether the system has
    inputs and parameters (each stage then reads the prepared coefficients of `_prepare`, constant over the
    step like u): `rate`, the call of the moment ODE the constants' comment names; `stage`, what each stage
    of the array step passes `_rate` after the moments; `one`, what the one-trajectory `_step_one` and
    `_rate_one` take after m (numpy); `fast_step`, the array step's call of `_step_one` on Python floats, and
    `scalar_test`, the fast path's test that the prepared coefficients are scalars too ("" without)."""
    prepared = ", prepared" if system.parameters else ""
    if rate_takes_prepared:   # JAX: `_advance` passes its prepared coefficients, () without parameters
        stage, rate = "u, prepared", "_rate(m, u, " + ("prepared" if system.parameters else "()") + ")"
    else:
        stage = "u" + prepared
        rate = f"_rate(m, {stage})"
    floats = ", [float(a) for a in prepared]" if system.parameters else ""
    return {"rate": rate, "stage": stage, "one": (", u" if system.inputs else "") + prepared,
            "fast_step": f"np.array(_step_one(m.tolist(){', u.tolist()' if system.inputs else ''}{floats}))",
            "scalar_test": " and not any(np.ndim(a) for a in prepared)" if system.parameters else ""}


def risk4_spelling(array_module: str) -> dict:
    """How shared/python_risk4.jinja spells its array operations: numpy's names under the module's name for its
    array library (np, jnp), and `|` / `&` between boolean arrays (`either`, `both`)."""
    names = ("where", "abs", "sqrt", "maximum", "minimum", "clip", "isnan", "isfinite", "arccos", "cbrt", "cos")
    return {**{name: f"{array_module}.{name}" for name in names}, "either": " | ", "both": " & "}


def step_atoms(system: MomentSystem, library: ArrayLibrary, input_at: str, function,
               program: Optional[python_program.ProgramTable] = None, printed: Optional[list] = None) -> list:
    """The assignments of the step's run-time atoms (name, value, text), its step program first: input i read as
    `input_at.format(i)`, cos/sin called as `function(kind)` (np.cos, math.cos, ca.cos); with `program` (the
    step program as data) the computed atoms are rows of its values; `printed`: the step program's
    `program_lines` by `library.program_printer`, when the caller has them."""
    printer = library.printer
    lines = _step_program(system, library, input_at, program, printed)
    for j, atom in enumerate(system.input_atoms):
        if atom.stage == "prepare":
            continue
        if atom.kind == "computed" and program is not None:
            value = f"coefficients[{program.output_index(atom.output)}]"
        elif atom.kind == "computed":
            value = atom.output
        elif atom.kind == "input":
            value = input_at.format(atom.phase[0][0])
        else:
            phase = phase_text(atom.phase, atom.offset, printer, input_at.format, atom.scales, atom.offset_atom)
            value = f"{function(atom.kind)}({phase})"
        lines.append({"name": printer.atom(j), "value": value, "text": atom.text})
    return lines


def _read_by_table(atoms: list, system: MomentSystem, indices, printer) -> list:
    """The step's assignments that a table step reading its computed atoms as rows of the program's values
    (python_program.atom_rows) still reads: the program's, and the atoms it takes by name. A local that
    nothing reads is still traced by JAX: the central bicycle's 695 slices of the folded coefficients
    (ir/fold.py) were a third of its jit(grad) compile (bench/bench_jax.py)."""
    names = {printer.atom(j) for j in range(len(system.input_atoms))}
    read = {printer.atom(j) for j in indices if system.input_atoms[j].kind != "computed"}
    return [line for line in atoms if line["name"] not in names or line["name"] in read]


def _step_program(system: MomentSystem, library: ArrayLibrary, input_at: str,
                  table: Optional[python_program.ProgramTable] = None, printed: Optional[list] = None) -> list:
    """The run-time coefficients computed once per step (MomentSystem.step_coefficients) as assignments the
    step's atom list carries before the atoms: its inputs bound, its temporaries, its outputs, each output
    checked (`_finite`: a NaN or infinite coefficient is an error, never a moment); as data (`program`), its
    inputs bound and one array of its outputs (`table`: JAX, whose `_finite` checks nothing)."""
    program = system.step_coefficients
    if not program:
        return []
    lines = []
    for name in program.inputs:
        if name.startswith("u"):
            index = int(name[1:])
            lines.append({"name": name, "value": input_at.format(index), "text": f"input {system.inputs[index]}"})
    if table is not None:
        lines.append({"name": "coefficients", "value": f"_program_values({table.constant}, {table.input_tuple}, "
                      "batch, dtype)", "text": f"the {len(table.output_names)} run-time coefficients, as data"})
        return lines
    texts = {a.output: a.text for a in system.input_atoms if a.kind == "computed"}
    checked = {system.input_atoms[j].output for j in system.computed_atoms}   # not the folded sums of them
    for name, value in program_lines(program, library.program_printer) if printed is None else printed:
        if name in checked:
            value = f"_finite({value}, {texts[name]!r})"
        lines.append({"name": name, "value": value, "text": texts.get(name, "shared by the coefficients below")})
    return lines


def _closure_data(system: MomentSystem, checked: bool) -> Optional[dict]:
    """An approximate closure's label (docstring, CLOSURE, check_closure); None for an exact system."""
    if not system.approximate:
        return None
    closure = system.closure
    how = ("`propagate` checks every step with `check_closure`" if checked else "call `check_closure(trajectory)` "
           "on what `propagate` returns (outside jax.jit)")
    paragraph, rows = closure_label(closure, "    ", how + ", which raises a ValueError naming the step and moment "
                                    "where a variance turns negative or a moment is not finite (CLOSURE lists them)")
    return {"method": closure.method, "order": closure.order, "closed": closure.closed, "derived": closure.derived,
            "paragraph": paragraph,
            "variances": list(closure.variances), "rows": rows}


def _example_start(system: MomentSystem) -> str:
    """The start of the docstring's example: the spec's laws, with a point 0.0 for each state that has none."""
    lawless = [system.declared_states[i] for law in system.initial_units if law.law is None for i in law.states]
    return f"initial_moments({', '.join(f'{name}=0.0' for name in lawless)})"


def _exports(system: MomentSystem, library: ArrayLibrary) -> list:
    """`__all__`: the public constants and functions the module templates write for this system."""
    names = ["COORDINATES", "STATES", "INPUTS", "DECLARED_STATES", "MOMENTS", "INDEX"]
    names += ["RAW_MOMENTS"] if system.central else []
    names += ["CLOSURE", "check_closure"] if system.approximate else []
    names += ["DISTURBANCE_MOMENTS"] if system.disturbance_moments else []
    names += ["PARAMETERS", "DEFAULT_PARAMETERS"] if system.parameters else []
    names += ["DT"] if system.time_step is not None else []
    names += ["step", "propagate"] + (["rhs"] if system.rhs is not None else [])
    names += ["initial_moments", "initial_moments_gaussian"]
    names += ["MEAN_VARIABLES", "mean"] if system.mean_vars else []
    if system.covariance_vars:
        names += ["COVARIANCE_VARIABLES", "covariance", "halfspace_risk"]
        names += ["CANCELLATION_LIMIT"] if library.cancellation_warning and not system.central else []
    names += ["to_raw", "from_raw"] if system.central else []
    return names + constraint_exports(system)


def constraint_exports(system: MomentSystem) -> list:
    """The names a Python-family module (numpy, JAX, CasADi) exports for the spec's constraints."""
    if not system.constraints:
        return []
    names = ["CONSTRAINTS", "CONSTRAINT_ARGS", "RISK_METHODS", "constraint_moments", "risk_bound", "risk",
             "boole_bound"]
    return names + (["constraint_central_moments"] if any(c.order == 4 for c in system.constraints) else [])


# Python compiles `a + b + c + ...` as a left-nested tree, and past about a thousand terms its compiler
# recurses too deep (an approximate closure's updates reach thousands): longer sums are parenthesised in
# chunks. Shorter sums, every exact system's so far, print as before.
LONGEST_SUM = 1000
SUM_CHUNK = 400


def _columns(names, sums, printer) -> list:
    """Per column of a function that returns one value per moment: `index`, `name`, the lines of its sum."""
    return [{"index": k, "name": names[k], "lines": _sum_lines(terms, printer)} for k, terms in enumerate(sums)]


def _sum_lines(terms, printer) -> list:
    """sum_lines, with a sum of more than LONGEST_SUM terms printed as parenthesised sums of SUM_CHUNK terms
    each (a chunk's terms grouped by their atoms as sum_lines groups them, so no group grows past a chunk)."""
    if len(terms) <= LONGEST_SUM:
        return sum_lines(terms, printer)
    out = []
    for start in range(0, len(terms), SUM_CHUNK):
        out.append("(" if start == 0 else "+ (")
        out += [f"    {line}" for line in sum_lines(terms[start:start + SUM_CHUNK], printer)]
        out.append(")")
    return out


def _law_units(system: MomentSystem, printer) -> list:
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
    return laws


def _initial_groups(system: MomentSystem, program_printer) -> list:
    groups = []
    for g, group in enumerate(system.initial_groups):
        k = len(group.states)
        groups.append({
            "index": g,
            "states": repr(tuple(system.declared_states[i] for i in group.states)),
            "laws": repr(group.laws),
            "needed": repr(group.needed),
            "means": [f"mean{i}" for i in range(k)],
            "covs": [(f"cov{i}_{j}", i, j) for i in range(k) for j in range(i, k)],
            "assignments": program_lines(group.program, program_printer),
            "outputs": list(group.program.output_names),
        })
    return groups


# Above this many moments the per-moment factor rows (_LAW_FACTORS, _GROUP_FACTORS) are printed as text that
# the module decodes at import: CPython compiles a tuple display of nested constant tuples in time that grows
# with the square of its length (the order-8 car's two tables of 1846 rows: 0.25 s of its 0.34 s import,
# bench/bench_python_import.py; as text 6 ms to compile and 15 ms to decode each), while smaller modules
# keep the literal tuples.
FACTOR_ROWS_AS_TEXT = 512


def factor_rows_as_text(system: MomentSystem) -> bool:
    return len(system.initial_unit_factors) > FACTOR_ROWS_AS_TEXT


def _factor_rows(factors, records, as_text: bool) -> list:
    """Each moment's factors (unit, key) as a tuple literal, or `as_text` as the string literal that the
    module's _factor_rows decodes: the pairs `unit:e1,e2` (the key's exponents) separated by spaces."""
    rows = [tuple((u, records[u].needed[j]) for u, j in row) for row in factors]
    if not as_text:
        return [repr(row) for row in rows]
    return [repr(" ".join(f"{u}:{','.join(map(str, key))}" for u, key in row)) for row in rows]


def _parameter_context(system: MomentSystem, library: ArrayLibrary) -> dict:
    """What the templates need for run-time parameters (nothing of it is used when there are none)."""
    program_printer = library.program_printer
    prepared = system.prepared_atoms
    if not system.parameters:
        initial_tables = "_TABLES"
    elif library.tables_check_params:
        initial_tables = "_law_tables(params)"
    else:
        initial_tables = "_law_tables(_checked(params))"
    if library.tables_check_params:
        law_tables = {"argument": "params", "unpack": "_checked(params)", "check": True}
    else:
        law_tables = {"argument": "values", "unpack": "values", "check": False}
    return {
        "parameters": [{"name": p.name, "default": repr(p.default), "local": system.parameter_local(i),
                        "description": comment_lines(p.description, 90)}
                       for i, p in enumerate(system.parameters)],
        "params_note": " params is checked like everywhere else; the moments already carry it."
                       if system.parameters else "",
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
        "has_parametric_laws": any(unit.outputs for unit in system.initial_units),
        "law_tables": law_tables,
        "initial_tables": initial_tables,
    }
