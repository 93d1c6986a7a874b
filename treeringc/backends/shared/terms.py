"""Stage 7: per-language printing. Each backend turns the IR into strings for its templates.

`sum_lines` is shared: it lays out one update as signed terms, grouping terms that share a run-time
input factor, and asks the language's printer for literals, powers and variable names.
"""
from __future__ import annotations

import math
from itertools import compress
from dataclasses import replace
from typing import TYPE_CHECKING, Callable, Dict, List, Sequence, Tuple

import sympy

from ... import budget
from ...ir.runtime import RuntimeProgram
from ..escape import UserText, comment_lines, user_text  # noqa: F401 - the backends import them from here
from ..stamps import options_key, stamp_text
from .risk_terms import by_arguments, grouped_sum, mean_shift

from ...ir.runtime import RuntimeProgram

if TYPE_CHECKING:
    from ...ir.types import Term


class TermPrinter:
    """What a language printer provides to `sum_lines`."""

    def literal(self, value: float) -> str:
        raise NotImplementedError

    def power(self, base: str, exponent: int) -> str:
        raise NotImplementedError

    def moment(self, index: int) -> str:
        raise NotImplementedError

    def atom(self, index: int) -> str:
        raise NotImplementedError


class PairwiseMinMax:
    """min and max of several arguments as nested calls of two (C++'s std::min, CasADi's fmin take two): a mixin
    for a SymPy code printer, placed before it in the bases; `min_function`/`max_function` name the calls."""

    min_function = "min"
    max_function = "max"

    def _nested(self, name, args):
        text = self._print(args[0])
        for arg in args[1:]:
            text = f"{name}({text}, {self._print(arg)})"
        return text

    def _print_Min(self, expr):
        return self._nested(self.min_function, expr.args)

    def _print_Max(self, expr):
        return self._nested(self.max_function, expr.args)


# step_batch of a split (or table) step runs over blocks of trajectories into a scratch block on the stack
# of N_MOMENTS (plus the table step's value rows) x block scalars, copied to `out` at the end, so that `out == m` stays correct: blocks of 64
# trajectories, fewer (down to 8) when N_MOMENTS x 64 would exceed BATCH_SCRATCH scalars.
BATCH_SCRATCH = 16384


def batch_block(n_moments: int) -> int:
    block = 64
    while block > 8 and n_moments * block > BATCH_SCRATCH:
        block //= 2
    return block


def _product(coefficient: float, factors: Sequence[str], printer: TermPrinter) -> tuple:
    """(sign, text) of coefficient * factors with the sign pulled out."""
    sign = "-" if coefficient < 0 else "+"
    magnitude = abs(coefficient)
    parts = list(factors)
    if magnitude != 1.0 or not parts:
        parts.insert(0, printer.literal(magnitude))
    return sign, " * ".join(parts)


def sum_lines(terms: Sequence[Term], printer: TermPrinter) -> List[str]:
    """Signed lines ('+ 2.0 * m3', '- a0 * (m1 + m2)'), first line unsigned when positive."""
    groups: dict = {}
    budget.check("printing the moment updates")
    for term in terms:
        groups.setdefault(term.input_powers, []).append(term)
    lines = []
    for powers, members in groups.items():
        atoms = [printer.atom(j) if powers[j] == 1 else printer.power(printer.atom(j), powers[j])
                 for j in compress(range(len(powers)), powers)]     # (a folded step has ~800 atoms)
        if atoms and len(members) > 1:
            inner = []
            for t in members:
                sign, text = _product(t.coefficient, [printer.moment(i) for i in t.factors], printer)
                inner.append(text if not inner and sign == "+" else f"{sign} {text}")
            if inner[0].startswith("- "):
                inner[0] = "-" + inner[0][2:]
            lines.append(("+", " * ".join(atoms) + " * (" + " ".join(inner) + ")"))
        else:
            for t in members:
                lines.append(_product(t.coefficient, atoms + [printer.moment(i) for i in t.factors], printer))
    if not lines:
        return [printer.literal(0.0)]
    out = []
    for position, (sign, text) in enumerate(lines):
        if position == 0:
            out.append(text if sign == "+" else f"-{text}")
        else:
            out.append(f"{sign} {text}")
    return out


def exponential_data(system, printer: TermPrinter):
    """The template data of a run-time exponential (None without one): A(u) m and b(u) row by row, spelled by
    `printer`, and the norm bound as text over locals r<i> = |u_i| and r<atom> = |prepared atom| (double
    literals, valid in every target); `fixed_norm` is its part without inputs, which the parameters' preparation
    checks against the substep limit (None when no prepared atom enters it), naming `fixed_parameter`."""
    exponential = system.exponential
    if exponential is None:
        return None

    def rows(terms_by_row):
        return [{"index": k, "name": system.moments[k], "lines": sum_lines(terms, printer)}
                for k, terms in enumerate(terms_by_row)]

    def norm_text(entries):
        parts = []
        for powers, prepared, coefficient in entries:
            factors = [f"r{i}" for i, p in enumerate(powers) for _ in range(p)]
            factors += [f"r{printer.atom(j)}" for j, p in prepared for _ in range(p)]
            parts.append(" * ".join([repr(float(coefficient))] + factors))
        return " + ".join(parts) if parts else "0.0"

    def atoms_read(entries):
        return [{"local": f"r{printer.atom(j)}", "atom": printer.atom(j)}
                for j in sorted({j for _, prepared, _ in entries for j, _ in prepared})]

    fixed = [((), prepared, c) for prepared, c in exponential.fixed_bound]
    fixed_atoms = atoms_read(fixed)
    read = {name for j, _ in (pair for _, prepared, _ in fixed for pair in prepared)
            for name in system.input_atoms[j].parameters}
    first = next((i for i, p in enumerate(system.parameters) if p.name in read), None)
    return {"linear": rows(exponential.linear), "forcing": rows(exponential.forcing),
            "norm": norm_text(exponential.norm_bound),
            "norm_inputs": sorted({i for powers, _, _ in exponential.norm_bound for i, p in enumerate(powers) if p}),
            "norm_atoms": atoms_read(exponential.norm_bound),
            "fixed_norm": norm_text(fixed) if fixed_atoms else None, "fixed_atoms": fixed_atoms,
            "fixed_parameter": None if first is None else {
                "index": first, "name": system.parameters[first].name,
                "reads": ", ".join(p.name for p in system.parameters if p.name in read)},
            "order": exponential.order, "theta": repr(float(exponential.theta)),
            "max_substeps": exponential.max_substeps,
            # A of parameters alone: the flow and the gain prepared once per call (RuntimeExponential.stage)
            "prepared": exponential.stage == "prepare",
            "forcing_rows": list(exponential.forcing_rows),
            "forcing_prepared": exponential.forcing_stage == "prepare",
            "flow_rows": _flow_rows(exponential) if exponential.stage == "prepare" else []}


def _flow_rows(exponential) -> List[dict]:
    """Per moment i of a prepared flow, the entries its step reads (RuntimeExponential.flow_pattern): `flow`,
    (slot in the row-major flow, moment j) pairs; `gain`, (slot in the gain, forcing row) pairs (one slot i
    when b reads no input, the gain then being G c)."""
    n, rows = len(exponential.linear), exponential.forcing_rows
    out = []
    for i, columns in enumerate(exponential.flow_pattern):
        reached = [r for r, k in enumerate(rows) if k in columns]
        if exponential.forcing_stage == "prepare":
            gain = [(i, None)] if reached else []
        else:
            gain = [(i * len(rows) + r, rows[r]) for r in reached]
        out.append({"index": i, "flow": [(i * n + j, j) for j in columns], "gain": gain})
    return out


def program_lines(program: RuntimeProgram, printer) -> List[Tuple[str, str]]:
    """(target, expression text) of every assignment of `program`, in order, spelled by `printer` (a SymPy code
    printer of the target language); templates only declare them (`t0 = ...`, `const double t0 = ...;`)."""
    lines = []
    for name, value in program.assignments:
        budget.check("printing the run-time programs")
        lines.append((name, printer.doprint(value)))
    return lines


def symbol_renaming(names: Dict[str, str]) -> Dict[sympy.Symbol, sympy.Symbol]:
    """The xreplace rule renaming a program's symbols `names` (old -> new spelling), without the names kept: an
    entry mapping a symbol to itself still counts as a change, and xreplace then rebuilds (re-derives) every
    sum and product above it (the normal closure's program: m<k> stays m<k>, most of its printing)."""
    return {sympy.Symbol(name, real=True): sympy.Symbol(spelled, real=True)
            for name, spelled in names.items() if spelled != name}


def closure_lines(system, printer, moment: Callable[[int], str]) -> List[Tuple[str, str]]:
    """The closure program (MomentSystem.closure_program, a log-normal closure's derived moments) as assignments
    before the step's updates: its inputs m<k> are the moment locals `moment(k)`, its outputs z<j> become the
    locals `moment(n_moments + j)` that the terms read as factors, its temporaries keep their names (zt<k>).
    Empty for every other system."""
    program = system.closure_program
    if not program:
        return []
    names = {name: moment(int(name[1:])) for name in program.inputs}
    names.update({name: moment(system.n_moments + int(name[1:])) for name in program.output_names})
    renamed = symbol_renaming(names)
    return [(names.get(name, name), printer.doprint_renamed(value, renamed))
            for name, value in program.assignments]


def phase_text(phase, offset: float, printer: TermPrinter, input_name: Callable[[int], str],
               scales: Sequence = (), offset_atom=None) -> str:
    parts = []
    for position, (i, c) in enumerate(phase):
        scale = scales[position] if position < len(scales) else None
        if scale is not None:
            parts.append(f"{printer.atom(scale)} * {input_name(i)}")
            continue
        parts.append(input_name(i) if c == 1.0 else f"{printer.literal(c)} * {input_name(i)}")
    text = " + ".join(parts)
    if offset:
        text += f" {'+' if offset > 0 else '-'} {printer.literal(abs(offset))}"
    if offset_atom is not None:
        text += f" + {printer.atom(offset_atom)}"
    return text


def stamp(system, options, tag=None) -> UserText:
    """The first comment of every generated file (treeringc.uptodate compares it to skip needless work). It
    names the spec file, so it is user text: templates print it through their context's filter; `tag` names
    the target (options.STAMP_TAGS)."""
    return user_text(stamp_text(system.version, system.source_name, system.source_sha256, options_key(options),
                                tag=tag))


def constraint_data(system, printer) -> list:
    """Per constraint: the moments, args and parameters it reads and E[g], E[g^2] (central coordinates: E[g],
    Var[g]) as a RuntimeProgram in the printer's spelling (moments m{index}, args arg{i}, parameters p{i},
    temporaries t{k}); `var` is set in central coordinates, `second` otherwise. At order 4, `higher` holds a
    second program whose four `values` are E[g], E[g^2], E[g^3], E[g^4] (raw) or E[g], Var[g] and the third and
    fourth central moments of g (central), after its `temporaries`; None at order 2."""
    import sympy

    from ...ir.runtime import runtime_program

    out = []
    for constraint in system.constraints:
        budget.check(f"printing constraint '{constraint.name}'")
        moments = sorted({i for _, factors in constraint.mean + constraint.second + constraint.variance
                          for i in factors} | {k for _, k in constraint.means})
        every_moment = sorted(set(moments) | {i for _, factors in sum(constraint.higher, ()) for i in factors})
        symbols = {i: sympy.Symbol(printer.moment(i), real=True) for i in every_moment}
        means = {symbol: symbols[k] for symbol, k in constraint.means}

        def total(terms):
            return sympy.Add(*[(coefficient.xreplace(means) if means else coefficient)
                               * sympy.Mul(*[symbols[i] for i in factors]) for coefficient, factors in terms])

        parameters = [f"p{i}" for i, p in enumerate(system.parameters) if p.name in constraint.parameters]
        inputs = [(str(s), s) for s in constraint.arg_symbols] + [(name, sympy.Symbol(name, real=True))
                                                                  for name in parameters]
        inputs += [(str(s), s) for s in symbols.values()]
        central = system.central
        last = ("g_var", total(constraint.variance)) if central else ("g_second", total(constraint.second))
        outputs = [("g_mean", total(constraint.mean)), last]

        def lines_of(outputs):
            """The program of `outputs` as (target, text) lines, and the symbols it reads."""
            constants = ()
            names = list(inputs)
            if central:
                outputs, constants = _keep_differences(outputs)
                names += [(name, sympy.Symbol(name, real=True)) for name, _ in constants]
            program = runtime_program(names, outputs)
            if constants:      # the named numbers come first, as temporaries of the program
                program = replace(program, temporaries=tuple(constants) + program.temporaries)
            return (program_lines(program, printer),
                    set().union(*[e.free_symbols for _, e in program.assignments]),
                    _reading(program, constraint.arg_symbols))

        lines, read, per_argument = lines_of(outputs)
        higher = None
        if constraint.order == 4:    # E[g]..E[g^4] (raw) or E[g], Var[g], mu_3, mu_4 (central): one program
            # central: E[g], Var[g], mu_3 and mu_4 as polynomials of the carriers over named moment combinations
            # (risk_terms.grouped_sum), which NAME_risk_many_C forms once for many discs. Raw: E[g^3], E[g^4]
            # from products of g's coefficients (`unexpanded`) grouped by carrier monomial in one expression
            # each, E[g] and E[g^2] as at order 2: raw E[g^3], E[g^4] cancel terms far larger than themselves,
            # so another order of their additions changes their rounding (docs/risk-bounds.md: named
            # combinations added in the polynomial's order were tried and not kept)
            if central:
                sums = outputs + list(zip(("g_third", "g_fourth"), map(total, constraint.higher)))
            elif constraint.unexpanded:
                sums = [(target, by_arguments(total(terms), constraint.arg_symbols))
                        for target, terms in zip(("g_third", "g_fourth"), constraint.unexpanded)]
            else:
                sums = list(zip(("g_third", "g_fourth"), map(total, constraint.higher)))
            base = [] if central else outputs
            parts, added, texts = [], [], []
            shift = mean_shift(outputs[0][1], constraint.arg_symbols) if central else None
            for target, value in sums:
                grouped = grouped_sum(target, value, constraint.arg_symbols, PARTIAL_SUM,
                                      shift=shift) if central else None
                if grouped is None:
                    grouped = _partial_sums(target, value, PARTIAL_SUM if central else None)
                parts += grouped[0]
                added += grouped[1]
                texts.append(grouped[2])
            every, _, reading = lines_of(base + parts)
            split = len(every) - len(parts)
            higher = {"moments": every_moment, "temporaries": every[:split - len(base)] + every[split:] + added,
                      "values": [line[1] for line in every[split - len(base):split]] + texts}
            higher.update(_hoisting(higher["temporaries"], reading))
        text = comment_lines(constraint.condition)
        out.append({
            "name": constraint.name,
            "args": list(constraint.args),
            "arg_names": [str(s) for s in constraint.arg_symbols],
            "unused_args": [str(s) for s in constraint.arg_symbols if s not in read],
            "parameters": parameters,
            "text": text[0] if text else "",
            "description": comment_lines(constraint.description, 96),
            "moments": moments,
            "temporaries": lines[:-2],
            "mean": lines[-2][1],
            "second": None if central else lines[-1][1],
            "var": lines[-1][1] if central else None,
            "order": constraint.order,
            "higher": higher,
            **_hoisting(lines[:-2], per_argument),
        })
    return out


def _reading(program, arg_symbols) -> set:
    """The names of `program`'s assignments that read an argument, directly or through another assignment."""
    import sympy

    reading = set(arg_symbols)
    for name, value in program.assignments:
        if value.free_symbols & reading:
            reading.add(sympy.Symbol(name, real=True))
    return {str(symbol) for symbol in reading}


def _hoisting(lines, reading) -> dict:
    """`lines` (temporaries) split for NAME_risk_many_C: `hoisted`, those that read no argument (computed once for
    every argument set), and `per_argument`, the others, each in program order."""
    return {"hoisted": [line for line in lines if line[0] not in reading],
            "per_argument": [line for line in lines if line[0] in reading]}


# terms per partial sum of E[g^3], E[g^4]: a sum of a hundred terms is a chain of a hundred dependent additions
# (C may not reassociate them), which cost the order-4 disc of the double integrator 3x its arithmetic
PARTIAL_SUM = 12


def _partial_sums(target: str, expression, chunk):
    """`expression`, a sum, as (target_k, partial sum) pairs of at most `chunk` terms each (None: one), in SymPy's
    order: independent chains that the processor overlaps; no lines of their own; and the text of their sum,
    the value."""
    import sympy

    terms = list(sympy.Add.make_args(expression))
    chunk = chunk or max(len(terms), 1)
    parts = [(f"{target}_{k}", sympy.Add(*terms[start:start + chunk]))
             for k, start in enumerate(range(0, len(terms), chunk))]
    return parts, [], " + ".join(name for name, _ in parts)


def _keep_differences(outputs):
    """Central constraints: the outputs with their sums un-distributed (2*x/3 - 2*ox/3 becomes 2*(x - ox)/3) and
    every numeric factor that is not a power of two named (k0, k1, ...: (name, number) pairs returned), because
    SymPy multiplies a number into a sum whenever it rebuilds their product: c*mu - c*ox rounds c*mu, which far
    from the origin is large, where c*(mu - ox) multiplies a difference that is exact. Powers of two stay
    numbers: multiplying by them is exact, distributed or not."""
    import sympy

    names = {}

    def exact(number) -> bool:
        if number.is_Rational:
            p, q = abs(int(number.p)), int(number.q)
            return p & (p - 1) == 0 and q & (q - 1) == 0
        return math.frexp(abs(float(number)))[0] == 0.5

    def protect(expr):
        if expr.is_Atom:
            return expr
        if expr.is_Pow:
            return sympy.Pow(protect(expr.base), expr.exp)
        if expr.is_Mul:
            coefficient, rest = expr.as_coeff_Mul()
            rest = sympy.Mul(*[protect(factor) for factor in sympy.Mul.make_args(rest)])
            if coefficient.is_Number and not exact(coefficient):
                magnitude = abs(coefficient)
                key = sympy.srepr(magnitude)
                if key not in names:
                    names[key] = (f"k{len(names)}", magnitude)
                symbol = sympy.Symbol(names[key][0], real=True)
                return (-symbol if coefficient < 0 else symbol) * rest
            return coefficient * rest
        return expr.func(*[protect(arg) for arg in expr.args])

    protected = [(name, protect(sympy.factor_terms(expr))) for name, expr in outputs]
    return protected, tuple(names.values())


def closure_label(closure, indent: str, how_to_check: str):
    """An approximate closure's label as comment lines (96 columns): the paragraph (what it closed and how a
    trajectory is checked, `how_to_check`) and one row per closed moment and per Taylor truncation."""
    rows = [f"{indent}{name} = {text}" for name, text in closure.closed] or [
        f"{indent}(none: no term read a moment above it)"]
    rows += [f"{indent}truncated: {text}" for text in closure.truncations]
    rows += [f"{indent}{name} = {text} (derived: computed before each step)" for name, text in closure.derived]
    paragraph = (closure.summary[0].upper() + closure.summary[1:] + ". The moments are an approximation, not "
                 f"exact: {how_to_check}. The central moments closed, and what replaced them in the step:")
    return comment_lines(paragraph, 96), [line for row in rows for line in comment_lines(row, 96)]
