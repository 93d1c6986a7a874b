"""What the C and C++ backends share: the layout of one step and the data their templates loop over.

The step is printed for speed as well as for reading:
- every moment and input is loaded into a local (`m3`, `u1`) before anything is stored, so `out` may alias `m`;
- only the moments, inputs and input atoms an update reads are loaded or computed (no unused locals);
- a product of moments used by more than one term is computed once (`p0 = m5 * m9`);
- terms sharing a coefficient share one multiplication by it (`c * (p0 + m17)`), and such a sum used by more
  than one update is computed once (`q0 = p0 + m17`), which is what rotations by a disturbance angle produce;
- terms sharing a run-time input factor share one multiplication by it (`a2 * (...)`);
- each sum is a balanced tree ((a + b) + (c + d) ...), one term per line, so its dependency chain has
  depth log2(terms) instead of terms, which matters when `propagate` chains steps.
Above SPLIT_ABOVE moments the step is split into chunks of CHUNK_SIZE updates (`StepLayout.part`: what a
chunk reads), each a function of its own, which keeps compile time and memory of large bases in check.
The printer decides every spelling (literals, powers, function names, the scalar type).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Dict, List, Sequence, Tuple

import sympy
from sympy.codegen.cfunctions import expm1

from ...ir.types import MomentSystem, Term, central_zero
from ...options import Options
from .terms import (TermPrinter, batch_block, comment_lines, constraint_data, exponential_data, phase_text,
                    program_lines, stamp)
from . import c_table
from ..escape import c_str as c_string

SignedTerm = Tuple[str, str]   # ("+" or "-", text of the magnitude)


def _flip(terms: Sequence[SignedTerm]) -> List[SignedTerm]:
    return [("-" if sign == "+" else "+", text) for sign, text in terms]


def balanced_lines(terms: Sequence[SignedTerm]) -> List[str]:
    """Lines of the sum of `terms` as a balanced tree; the first term carries a unary minus if negative.

    The right operand of every addition is parenthesised (left ones need no parentheses: + is
    left-associative), and a right operand whose first term is negative is subtracted with its signs flipped,
    which is exact in floating point."""
    if not terms:
        raise ValueError("an empty sum has no lines")
    if len(terms) == 1:
        sign, text = terms[0]
        return [text if sign == "+" else f"-{text}"]
    half = (len(terms) + 1) // 2
    left, right = list(terms[:half]), list(terms[half:])
    lines = balanced_lines(left)
    operator = right[0][0]
    if operator == "-":
        right = _flip(right)
    if len(right) == 1:
        return lines + [f"{operator} {right[0][1]}"]
    inner = balanced_lines(right)
    opened = [f"{operator} (" + inner[0]] + ["   " + line for line in inner[1:]]
    opened[-1] += ")"
    return lines + opened


def inline_sum(terms: Sequence[SignedTerm]) -> str:
    return " ".join(line.strip() for line in balanced_lines(terms))


def count_operations(text: str) -> int:
    """Binary arithmetic operations in printed code: the printers always surround them by spaces, and a
    unary minus never is."""
    return sum(text.count(f" {op} ") for op in "*+-")


class CFamilyTerms(TermPrinter):
    """What the C and C++ printers share: integer powers as products, index-based local names. Listed
    before SymPy's printer in the bases, so these methods win."""

    def _print_Float(self, expr):
        return self.literal(float(expr))

    def _print_Pow(self, expr):
        if expr.exp.is_Integer and expr.exp > 0:
            # parenthesised: the product may land in a denominator (a / (x * x))
            text = self.power(self.parenthesize(expr.base, 100), int(expr.exp))
            return text if expr.exp == 1 else f"({text})"
        return super()._print_Pow(expr)

    def power(self, base: str, exponent: int) -> str:
        return " * ".join([base] * exponent)

    def moment(self, index: int) -> str:
        return f"m{index}"

    def atom(self, index: int) -> str:
        return f"a{index}"

    def table_literal(self, value: float) -> str:
        """A coefficient in a table of the table step (c_table): by default the literal itself."""
        return self.literal(value)

    def table_coefficient(self, text: str) -> str:
        """A coefficient read from a table, as the step multiplies by it."""
        return text

    def table_term(self, offset: int, weighted: bool, packing=None) -> str:
        """Term `offset` of a row of the table step: the row's coefficients `cf`, input groups `gr` and value
        columns `cl` start at its first term. `packing` "group": `cl` holds column + 65536 x group in one
        word; "pair": the columns of terms 2k and 2k + 1 in word k (low half first)."""
        coefficient = self.table_coefficient(f"cf[{offset}]")
        if packing == "group":
            return f"{coefficient} * w[cl[{offset}] >> 16] * v[cl[{offset}] & 0xFFFFu]"
        if packing == "pair":
            word = f"cl[{offset // 2}]"
            return f"{coefficient} * v[{word} & 0xFFFFu]" if offset % 2 == 0 else f"{coefficient} * v[{word} >> 16]"
        weight = f" * w[gr[{offset}]]" if weighted else ""
        return f"{coefficient}{weight} * v[cl[{offset}]]"


@dataclass(frozen=True)
class StepPart:
    """The updates of one chunk of a step (or of the whole step) and the locals they read."""

    updates: List[int]
    moments: List[int]
    direct_inputs: List[int]      # inputs read by the updates themselves
    atom_inputs: List[int]        # inputs read only to compute cos/sin atoms
    inputs: List[int]
    atoms: List[int]              # input atoms other than plain inputs (cos/sin)
    products: List[Tuple[int, ...]]
    sums: List[str]
    prepared: List[int] = field(default_factory=list)   # prepared atoms read (loaded from the coefficients)


class StepLayout:
    """The locals and update expressions of one step of `system`, spelled by `printer`."""

    def __init__(self, system: MomentSystem, printer: TermPrinter):
        self.system = system
        self.printer = printer
        self.products = self._shared_products()
        used_atoms = sorted({j for terms in system.updates for t in terms for j, p in enumerate(t.input_powers) if p})
        self.atoms = [j for j in used_atoms if system.input_atoms[j].kind in ("cos", "sin")]
        # Two passes: the first finds the factored sums (x + y) used more than once, the second names them.
        self.sums: Dict[str, str] = {}
        self._sum_uses: Dict[str, int] = {}
        self._reading: List[str] = []
        for terms in system.updates:
            self._sum(terms)
        shared = [text for text, count in self._sum_uses.items() if count > 1]
        self.sums = {text: f"q{k}" for k, text in enumerate(shared)}
        self.update_sums: List[List[str]] = []    # the shared sums each update reads
        self.updates = []
        for terms in system.updates:
            self._reading: List[str] = []
            self.updates.append(self._sum(terms))
            self.update_sums.append(self._reading)
        whole = self.part(range(len(system.updates)))
        self.direct_inputs, self.atom_inputs, self.inputs = whole.direct_inputs, whole.atom_inputs, whole.inputs
        self.moments = whole.moments

    def part(self, indices: Sequence[int]) -> "StepPart":
        """What the updates `indices` read, in the order the whole step defines it: a chunk of a split step
        loads and computes only these (every other local would be unused, an error under -Werror)."""
        system = self.system
        terms = [t for k in indices for t in system.updates[k]]
        used_atoms = sorted({j for t in terms for j, p in enumerate(t.input_powers) if p})
        atoms = [j for j in self.atoms if j in used_atoms]
        direct = sorted({system.input_atoms[j].phase[0][0] for j in used_atoms
                         if system.input_atoms[j].kind == "input"})
        atom_inputs = sorted({i for j in atoms for i, _ in system.input_atoms[j].phase})
        factors = {t.factors for t in terms}
        read_sums = {text for k in indices for text in self.update_sums[k]}
        return StepPart(
            updates=list(indices),
            moments=sorted({i for t in terms for i in t.factors}),
            direct_inputs=direct, atom_inputs=atom_inputs, inputs=sorted(set(direct) | set(atom_inputs)),
            atoms=atoms,
            products=[f for f in self.products if f in factors],
            sums=[text for text in self.sums if text in read_sums],
            prepared=[j for j in used_atoms if system.input_atoms[j].stage == "prepare"])

    def _shared_products(self) -> Dict[Tuple[int, ...], int]:
        uses: Dict[Tuple[int, ...], int] = {}
        for terms in self.system.updates:
            for term in terms:
                if len(term.factors) > 1:
                    uses[term.factors] = uses.get(term.factors, 0) + 1
        shared = [factors for factors, count in uses.items() if count > 1]
        return {factors: k for k, factors in enumerate(sorted(shared, key=lambda f: (len(f), f)))}

    def input_name(self, i: int) -> str:
        return f"u{i}"

    def atom_name(self, j: int) -> str:
        atom = self.system.input_atoms[j]
        return self.input_name(atom.phase[0][0]) if atom.kind == "input" else self.printer.atom(j)

    def _state_part(self, factors: Tuple[int, ...]) -> List[str]:
        if factors in self.products:
            return [f"p{self.products[factors]}"]
        return [self.printer.moment(i) for i in factors]

    def _product(self, coefficient: float, factors: Sequence[str]) -> SignedTerm:
        parts = list(factors)
        magnitude = abs(coefficient)
        if magnitude != 1.0 or not parts:
            parts.insert(0, self.printer.literal(magnitude))
        return ("-" if coefficient < 0 else "+", " * ".join(parts))

    def _factored(self, products: Sequence[Tuple[float, List[str]]]) -> List[SignedTerm]:
        """Signed terms of sum(coefficient * factors), terms sharing a coefficient magnitude (other than 1)
        multiplied by it once: c * x + c * y - c * z becomes c * (x + y - z)."""
        by_magnitude: Dict[float, List[Tuple[float, List[str]]]] = {}
        for coefficient, factors in products:
            key = abs(coefficient) if factors and abs(coefficient) != 1.0 else ("alone", len(by_magnitude))
            by_magnitude.setdefault(key, []).append((coefficient, factors))
        signed: List[SignedTerm] = []
        for key, members in by_magnitude.items():
            if len(members) == 1:
                signed.append(self._product(*members[0]))
                continue
            inner = [self._product(1.0 if c > 0 else -1.0, factors) for c, factors in members]
            sign = inner[0][0]
            if sign == "-":
                inner = _flip(inner)
            text = inline_sum(inner)
            self._sum_uses[text] = self._sum_uses.get(text, 0) + 1
            shared = self.sums.get(text)
            if shared:
                self._reading.append(text)
            signed.append((sign, f"{self.printer.literal(key)} * {shared if shared else '(' + text + ')'}"))
        return signed

    def _sum(self, terms: Sequence[Term]) -> List[str]:
        groups: Dict[tuple, List[Term]] = {}
        for term in terms:
            groups.setdefault(term.input_powers, []).append(term)
        plain: List[Tuple[float, List[str]]] = []
        signed: List[SignedTerm] = []
        for powers, members in groups.items():
            atoms = [self.atom_name(j) if p == 1 else self.printer.power(self.atom_name(j), p)
                     for j, p in enumerate(powers) if p]
            if not atoms:
                plain += [(t.coefficient, self._state_part(t.factors)) for t in members]
            elif len(members) > 1:
                inner = self._factored([(t.coefficient, self._state_part(t.factors)) for t in members])
                sign = inner[0][0]
                if sign == "-":
                    inner = _flip(inner)
                signed.append((sign, " * ".join(atoms) + " * (" + inline_sum(inner) + ")"))
            else:
                signed += [self._product(t.coefficient, atoms + self._state_part(t.factors)) for t in members]
        signed = self._factored(plain) + signed
        if not signed:
            return [self.printer.literal(0.0)]
        return balanced_lines(signed)

    def atom_value(self, j: int, function_name) -> str:
        atom = self.system.input_atoms[j]
        # a phase coefficient that is a parameter is read from the coefficients (c->a3 * u0)
        reads = any(s is not None for s in atom.scales) or atom.offset_atom is not None
        scaled = _CoefficientNames(self.printer) if reads else self.printer
        phase = phase_text(atom.phase, atom.offset, scaled, self.input_name, atom.scales, atom.offset_atom)
        return f"{function_name(atom.kind)}({phase})"

    def product_value(self, factors: Tuple[int, ...]) -> str:
        return " * ".join(self.printer.moment(i) for i in factors)

    def operations(self) -> Dict[str, int]:
        """Arithmetic per step after folding: multiplications and additions, and cos/sin calls."""
        products = sum(len(f) - 1 for f in self.products) + sum(count_operations(text) for text in self.sums)
        phases = sum(count_operations(phase_text(self.system.input_atoms[j].phase, self.system.input_atoms[j].offset,
                                                 self.printer, self.input_name)) for j in self.atoms)
        updates = sum(count_operations(" ".join(lines)) for lines in self.updates)
        return {"arithmetic": products + phases + updates, "transcendental": len(self.atoms)}


class _CoefficientNames:
    """A printer whose atoms are members of the coefficient struct: c->a3."""

    def __init__(self, printer):
        self.printer = printer

    def literal(self, value: float) -> str:
        return self.printer.literal(value)

    def atom(self, index: int) -> str:
        return f"c->{self.printer.atom(index)}"


class ProgramPrinting:
    """How the C and C++ printers spell a RuntimeProgram (mixed in before the language's printer): every number
    a literal of the language (2 is 2.0, Scalar(2.0) in C++), 1/3 a division of literals, integer powers as
    products (a negative one as 1 over the product), sinc on one line."""

    def _print_Integer(self, expr):
        return self.literal(float(expr))

    def _print_Rational(self, expr):
        return f"({self.literal(float(expr.p))} / {self.literal(float(expr.q))})"

    def _print_Pow(self, expr):
        if expr.exp.is_Integer and expr.exp < 0:
            positive = self._print(expr.base ** -expr.exp)
            return f"({self.literal(1.0)} / ({positive}))"
        if expr.exp == sympy.Rational(1, 2):
            return f"{self.math_function('sqrt')}({self._print(expr.base)})"
        if expr.exp.is_Integer:
            return super()._print_Pow(expr)
        exponent = self.literal(float(expr.exp)) if expr.exp.is_Number else self._print(expr.exp)
        return f"{self.math_function('pow')}({self._print(expr.base)}, {exponent})"

    def _print_sinc(self, expr):
        x = self._print(expr.args[0])
        return (f"(({x}) != {self.literal(0.0)} ? {self.math_function('sin')}({x}) / ({x}) "
                f": {self.literal(1.0)})")


def program_locals(program, printer, scalar: str) -> List[dict]:
    """`const <scalar> name = value;` data of every assignment of a RuntimeProgram."""
    return [{"name": name, "value": text} for name, text in program_lines(program, printer)]


def parameter_data(system: MomentSystem, printer, scalar: str) -> dict:
    """Template data of the coefficient struct and NAME_prepare (empty lists when there are no parameters).

    NAME_prepare returns 0, or 1 + the index of the first bad parameter: one that is not finite, that makes
    a law invalid (the parameter reported is the first the failed condition depends on), or that makes a
    prepared coefficient non-finite (the first parameter that coefficient depends on)."""
    if not system.parameters:
        return {"parameters": [], "prepared": [], "check_locals": [], "parameter_checks": [], "prepare_locals": [],
                "n_params": 0}
    position = {p.name: i for i, p in enumerate(system.parameters)}
    prepared = []
    for j in system.prepared_atoms:
        atom = system.input_atoms[j]
        prepared.append({"name": printer.atom(j), "text": comment_lines(atom.text)[0],
                         "code": 1 + (position[atom.parameters[0]] if atom.parameters else 0)})
    return {
        "parameters": [{"name": p.name, "c_name": c_string(p.name), "default": _c_double(p.default),
                        "local": system.parameter_local(i), "code": i + 1,
                        "text": comment_lines(p.name + (": " + p.description if p.description else ""))[0]}
                       for i, p in enumerate(system.parameters)],
        "check_locals": program_locals(system.checks, printer, scalar),
        "parameter_checks": [{"name": c.name, "relation": c.relation, "code": c.parameter + 1,
                              "text": comment_lines(system.parameters[c.parameter].name + ": " + c.message)[0]}
                             for c in system.parameter_checks],
        "prepare_locals": program_locals(system.prepare, printer, scalar),
        "prepared": prepared,
        "n_params": len(system.parameters),
    }


def _c_double(value: float) -> str:
    text = repr(float(value))
    return text if "." in text or "e" in text or "n" in text else text + ".0"


def point_start(system: MomentSystem, printer: TermPrinter, function_name) -> Tuple[list, list]:
    """Locals and per-moment products for `initial_moments` from a point x0 (angles as angles).

    State s is x0[s]; a polynomial state enters as s{i} = x0[i], an angle as c{i} = cos(x0[i]) and
    n{i} = sin(x0[i]), each only when some moment needs it. Returns (locals, values)."""
    needs_cos, needs_sin, needs_poly = set(), set(), set()
    for factors in system.initial_factors:
        for i, j in factors:
            state = system.initial_states[i]
            key = state.needed[j]
            if state.is_angle:
                if key[0]:
                    needs_cos.add(i)
                if key[1]:
                    needs_sin.add(i)
            else:
                needs_poly.add(i)
    if system.central:   # a point start: only the means are nonzero
        needs_poly = {i for i in needs_poly if (1,) in system.initial_states[i].needed}
        needs_cos = {i for i in needs_cos if (1, 0) in system.initial_states[i].needed}
        needs_sin = {i for i in needs_sin if (0, 1) in system.initial_states[i].needed}
    locals_ = []
    for i, state in enumerate(system.initial_states):
        if i in needs_poly:
            locals_.append({"name": f"s{i}", "value": f"x0[{i}]", "text": comment_lines(state.name)[0]})
        if i in needs_cos:
            locals_.append({"name": f"c{i}", "value": f"{function_name('cos')}(x0[{i}])", "text": comment_lines(f"cos({state.name})")[0]})
        if i in needs_sin:
            locals_.append({"name": f"n{i}", "value": f"{function_name('sin')}(x0[{i}])", "text": comment_lines(f"sin({state.name})")[0]})
    if system.central:
        return locals_, _central_point_values(system, printer)
    values = [" * ".join(names) if names else printer.literal(1.0) for names in point_factors(system)]
    return locals_, values


def point_factors(system: MomentSystem) -> List[List[str]]:
    """Per moment of a point start (not central), the locals it multiplies, a power as repeated names."""
    rows = []
    for factors in system.initial_factors:
        names: List[str] = []
        for i, j in factors:
            state = system.initial_states[i]
            key = state.needed[j]
            if state.is_angle:
                names += [f"c{i}"] * key[0] + [f"n{i}"] * key[1]
            else:
                names += [f"s{i}"] * key[0]
        rows.append(names)
    return rows


def point_start_table(system: MomentSystem, locals_: list) -> dict:
    """initial_moments as tables (with the table step): the locals into x (x[last] = 1), and each moment the
    product of its row of x, left to right as the straight-line product (so bit for bit the same)."""
    slot = {local["name"]: k for k, local in enumerate(locals_)}
    starts, indices = [0], []
    for names in point_factors(system):
        indices += [slot[name] for name in names] or [len(locals_)]
        starts.append(len(indices))
    index_type = "unsigned short" if max(len(indices), len(locals_) + 1) <= 0xFFFF else "unsigned int"
    return {"n_locals": len(locals_), "starts": c_table.number_rows([str(v) for v in starts]),
            "factors": c_table.number_rows([str(v) for v in indices]), "n_factors": len(indices),
            "index_type": index_type}


def _central_point_values(system: MomentSystem, printer: TermPrinter) -> list:
    """A point start in central coordinates: each mean is the state (or its cos/sin), every central moment 0."""
    values = []
    for k, factors in enumerate(system.initial_factors):
        value = printer.literal(0.0)
        if sum(system.exponents[k]) == 1:
            ((i, j),) = factors
            state = system.initial_states[i]
            key = state.needed[j]
            value = (f"c{i}" if key == (1, 0) else f"n{i}") if state.is_angle else f"s{i}"
        values.append(value)
    return values


def conversions(system: MomentSystem, printer: TermPrinter) -> dict:
    """to_raw / from_raw of a central system: the entries each reads, and one balanced sum per entry."""
    if not system.central:
        return {"raw_moment_names": [], "to_raw": None, "from_raw": None}

    def lines(polynomials, names):
        out = []
        for k, terms in enumerate(polynomials):
            signed = []
            for term in terms:
                parts = [printer.moment(i) for i in term.factors]
                magnitude = abs(term.coefficient)
                if magnitude != 1.0 or not parts:
                    parts.insert(0, printer.literal(magnitude))
                signed.append(("-" if term.coefficient < 0 else "+", " * ".join(parts)))
            out.append({"index": k, "text": comment_lines(names[k])[0],
                        "lines": balanced_lines(signed) if signed else [printer.literal(0.0)]})
        return out

    def reads(polynomials):
        return sorted({i for polynomial in polynomials for term in polynomial for i in term.factors})

    return {
        "raw_moment_names": [c_string(name) for name in system.raw_moments],
        "to_raw": {"lines": lines(system.to_raw, system.raw_moments), "reads": reads(system.to_raw)},
        "from_raw": {"lines": lines(system.from_raw, system.moments), "reads": reads(system.from_raw)},
    }



def gaussian_start(system: MomentSystem, printer) -> dict:
    """Template data of `initial_moments_gaussian`: per initial group, the array reads binding its program's
    inputs (mean[a], the upper triangle cov[a * k + b], rest[r], or 0) and the program's lines, filling the
    group's moments g<group>[j]; then each moment as a product of those; and the covariance entries that
    must be zero."""
    start = system.gaussian_start
    k = len(start.states)
    zero = printer.literal(0.0)

    def read(binding):
        kind = binding[0]
        if kind == "mean":
            return f"mean[{binding[1]}]"
        if kind == "cov":
            return f"cov[{binding[1] * k + binding[2]}]"
        if kind == "rest":
            return f"rest[{binding[1]}]"
        return zero

    groups, read_kinds, uses_math, uses_expm1 = [], set(), False, False
    for g, (group, bindings) in enumerate(zip(system.initial_groups, start.bindings)):
        if not group.needed:
            continue
        program = group.program
        used = {symbol.name for _, value in program.assignments for symbol in value.free_symbols}
        reads = [(name, read(binding)) for name, binding in bindings if name in used]
        read_kinds |= {binding[0] for name, binding in bindings if name in used}
        lines = program_lines(program, printer)
        outputs = set(program.output_names)
        uses_math = uses_math or any(value.atoms(*_FUNCTIONS) for _, value in program.assignments)
        uses_expm1 = uses_expm1 or any(value.has(expm1) for _, value in program.assignments)
        groups.append({"index": g, "size": len(group.needed), "reads": reads,
                       "temporaries": [(name, text) for name, text in lines if name not in outputs],
                       "outputs": [(int(name[1:]), text) for name, text in lines if name in outputs]})
    # x < 0 || x > 0 rather than x != 0, which -Wfloat-equal flags
    checks = [f"cov[{i}] < {zero} || cov[{i}] > {zero}" for a, b in start.independent for i in (a * k + b, b * k + a)]
    values = [zero if system.central and central_zero(exponents, [system.initial_groups[g].needed[j] for g, j in row])
              else " * ".join(f"g{g}[{j}]" for g, j in row) if row else printer.literal(1.0)
              for exponents, row in zip(system.exponents, system.initial_group_factors)]
    return {
        "n_gaussian": k,
        "n_rest": len(start.rest),
        "groups": groups,
        "moment_values": values,
        "reads_mean": "mean" in read_kinds,
        "reads_cov": "cov" in read_kinds or bool(checks),
        "reads_rest": "rest" in read_kinds,
        "checks": checks,
        "state_rows": _state_rows(system, start.states),
        "rest_rows": _state_rows(system, start.rest),
        "uses_math": uses_math,
        "uses_expm1": uses_expm1,      # central coordinates: the angles' closed forms factor out expm1
    }


_FUNCTIONS = (sympy.exp, sympy.cos, sympy.sin)


def _state_rows(system: MomentSystem, indices: Sequence[int]) -> List[str]:
    """(position, name) comment rows of some declared states, angles marked."""
    rows = []
    for position, i in enumerate(indices):
        angle = " (angle, in radians)" if system.initial_states[i].is_angle else ""
        rows.append(f"{position:4d}  {system.declared_states[i]}{angle}")
    return comment_lines("\n".join(rows), 96)


# A step of more than SPLIT_ABOVE moments is emitted as chunk functions of CHUNK_SIZE updates each: one
# straight-line function of thousands of terms costs gcc minutes and gigabytes in register allocation (the
# order-6 car, 607 moments: about 100 s and 1.2 GiB at -O2, split: 12 s and 0.3 GiB), while below a few
# hundred moments one function compiles in seconds and runs faster (bench/bench_c_compile.py and
# docs/c-cpp.md give the figures). Module constants, so that tests can force splitting on a small system.
SPLIT_ABOVE = 256
CHUNK_SIZE = 32
def _part_data(layout: StepLayout, part: StepPart, printer: TermPrinter, function_name) -> dict:
    """The template data of one part of the step: what step_body loops over."""
    system = layout.system
    slots = {j: slot for slot, j in enumerate(layout.atoms)}
    return {
        "prepared_atoms": [{"name": printer.atom(j), "text": comment_lines(system.input_atoms[j].text)[0]}
                           for j in part.prepared],
        "loaded_moments": part.moments,
        "loaded_inputs": part.inputs,
        "direct_inputs": part.direct_inputs,     # read by the updates themselves
        "atom_inputs": part.atom_inputs,         # read only to compute cos/sin atoms
        "atoms": [{"name": printer.atom(j), "value": layout.atom_value(j, function_name), "slot": slots[j],
                   "text": comment_lines(system.input_atoms[j].text)[0]} for j in part.atoms],
        "products": [{"name": f"p{layout.products[f]}", "value": layout.product_value(f)} for f in part.products]
        + [{"name": layout.sums[text], "value": text} for text in part.sums],
        "updates": [{"index": k, "text": comment_lines(system.moments[k])[0], "lines": layout.updates[k]}
                    for k in part.updates],
    }


def context(system: MomentSystem, printer: TermPrinter, scalar: str, function_name, options: Options) -> dict:
    """Template data shared by the C and C++ templates; `function_name(kind)` spells cos/sin. Large steps
    are emitted as tables driven by loops (c_table; `table` is then set and the straight-line data empty).
    The table step reads prepared atoms (run-time parameters) from the coefficient struct as it reads
    input atoms."""
    initial_locals, initial_values = point_start(system, printer, function_name)
    gaussian = gaussian_start(system, printer)
    # a run-time exponential has no table step
    if system.exponential is None and c_table.chosen(system, options.step_style):
        table = c_table.context(system, printer, function_name, _CoefficientNames)
        if system.initial_default is not None:
            table["initial_default"] = c_table.number_rows([printer.table_literal(v) for v in system.initial_default])
        table["point_start"] = None if system.central else point_start_table(system, initial_locals)
        whole, chunks, operations, trig = {"atoms": []}, [], table["operations"], table["uses_trig"]
    else:
        table, (whole, chunks, operations, trig) = None, _straight_line(system, printer, function_name)
    rhs = None
    if system.rhs is not None:   # dm/dt of the moment ODE: laid out like a step over the rhs terms
        rhs_layout = StepLayout(replace(system, updates=system.rhs), printer)
        rhs = _part_data(rhs_layout, rhs_layout.part(range(system.n_moments)), printer, function_name)
    exponential = exponential_data(system, printer)
    if exponential is not None:   # A(u) m and b(u) of the run-time exponential, laid out like steps
        for key in ("linear", "forcing"):
            part_layout = StepLayout(replace(system, updates=getattr(system.exponential, key)), printer)
            exponential[key + "_part"] = _part_data(part_layout, part_layout.part(range(system.n_moments)), printer,
                                                   function_name)
    return {
        "rhs": rhs,
        "exponential": exponential,
        "system": system,
        "stamp": stamp(system, options),
        "description": comment_lines("\n\n".join((system.description,) + system.notes)
                                     if system.description else "\n\n".join(system.notes), 96),
        "time_step": None if system.time_step is None else repr(float(system.time_step)),
        "prefix": system.name,
        "macro_prefix": system.name.upper(),
        "scalar": scalar,
        "n_states": len(system.declared_states),
        "n_inputs": len(system.inputs),
        "n_moments": system.n_moments,
        "moment_names": [c_string(name) for name in system.moments],
        "moment_rows": comment_lines("\n".join(f"{k:4d}  {name}" for k, name in enumerate(system.moments)), 96),
        "state_rows": comment_lines("\n".join(f"{i:4d}  {name}{' (angle, in radians)' if s.is_angle else ''}"
                                              for i, (name, s) in enumerate(zip(system.declared_states,
                                                                                 system.initial_states))), 96),
        "input_rows": comment_lines("\n".join(f"{i:4d}  {name}" for i, name in enumerate(system.inputs)), 96),
        **whole,
        "whole": whole,
        "table": table,
        # the split step (empty below CHUNK_SIZE moments, where the step is one function)
        "chunks": chunks,
        "chunk_size": CHUNK_SIZE,
        "batch_block": table["batch_block"] if table else batch_block(system.n_moments),
        # step_batch computes cos/sin atoms for blocks of this many trajectories first, since a loop with
        # calls to cos/sin does not vectorise
        "atom_block": 64,
        "initial_locals": initial_locals,
        "initial_values": initial_values,
        "uses_math": trig or bool(exponential) or any(s.is_angle for s in system.initial_states)
        or gaussian["uses_math"] or bool(system.constraints),
        "gaussian": gaussian,
        "initial_default": None if system.initial_default is None
        else [printer.literal(v) for v in system.initial_default],
        "constraints": constraint_data(system, printer),
        "constraint_names": [c_string(c.name) for c in system.constraints],
        "operations": operations,
        "central": system.central,
        **conversions(system, printer),
    }


def _straight_line(system: MomentSystem, printer: TermPrinter, function_name):
    """(whole step, chunks, operations, whether the step calls cos/sin) of the straight-line step."""
    layout = StepLayout(system, printer)
    whole = _part_data(layout, layout.part(range(system.n_moments)), printer, function_name)
    chunks = []
    if system.n_moments > SPLIT_ABOVE:
        for number, first in enumerate(range(0, system.n_moments, CHUNK_SIZE)):
            indices = range(first, min(first + CHUNK_SIZE, system.n_moments))
            chunks.append(dict(_part_data(layout, layout.part(indices), printer, function_name), number=number))
    return whole, chunks, layout.operations(), bool(layout.atoms)
