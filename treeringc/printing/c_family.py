"""What the C and C++ backends share: the layout of one step and the data their templates loop over.

The step is printed for speed as well as for reading:
- every moment and input is loaded into a local (`m3`, `u1`) before anything is stored, so `out` may alias `m`;
- only the moments, inputs and input atoms an update reads are loaded or computed (no unused locals);
- a product of moments used by more than one term is computed once (`p0 = m5 * m9`);
- terms sharing a run-time input factor share one multiplication by it (`a2 * (...)`);
- each sum is a balanced tree ((a + b) + (c + d) ...), one term per line, so its dependency chain has
  depth log2(terms) instead of terms, which matters when `propagate` chains steps.
The printer decides every spelling (literals, powers, function names, the scalar type).
"""
from __future__ import annotations

from typing import Dict, List, Sequence, Tuple

from ..ir import MomentSystem, Term
from . import TermPrinter, comment_lines, phase_text, stamp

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


class StepLayout:
    """The locals and update expressions of one step of `system`, spelled by `printer`."""

    def __init__(self, system: MomentSystem, printer: TermPrinter):
        self.system = system
        self.printer = printer
        self.products = self._shared_products()
        used_atoms = sorted({j for terms in system.updates for t in terms for j, p in enumerate(t.input_powers) if p})
        self.atoms = [j for j in used_atoms if system.input_atoms[j].kind != "input"]
        self.updates = [self._sum(terms) for terms in system.updates]
        used_inputs = {system.input_atoms[j].phase[0][0] for j in used_atoms if system.input_atoms[j].kind == "input"}
        used_inputs |= {i for j in self.atoms for i, _ in system.input_atoms[j].phase}
        self.inputs = sorted(used_inputs)
        read = {i for terms in system.updates for t in terms for i in t.factors}
        self.moments = sorted(read)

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

    def _sum(self, terms: Sequence[Term]) -> List[str]:
        groups: Dict[tuple, List[Term]] = {}
        for term in terms:
            groups.setdefault(term.input_powers, []).append(term)
        signed: List[SignedTerm] = []
        for powers, members in groups.items():
            atoms = [self.atom_name(j) if p == 1 else self.printer.power(self.atom_name(j), p)
                     for j, p in enumerate(powers) if p]
            if atoms and len(members) > 1:
                inner = [self._product(t.coefficient, self._state_part(t.factors)) for t in members]
                sign = inner[0][0]
                if sign == "-":
                    inner = _flip(inner)
                signed.append((sign, " * ".join(atoms) + " * (" + inline_sum(inner) + ")"))
            else:
                signed += [self._product(t.coefficient, atoms + self._state_part(t.factors)) for t in members]
        if not signed:
            return [self.printer.literal(0.0)]
        return balanced_lines(signed)

    def atom_value(self, j: int, function_name) -> str:
        atom = self.system.input_atoms[j]
        return f"{function_name(atom.kind)}({phase_text(atom.phase, atom.offset, self.printer, self.input_name)})"

    def product_value(self, factors: Tuple[int, ...]) -> str:
        return " * ".join(self.printer.moment(i) for i in factors)

    def operations(self) -> Dict[str, int]:
        """Arithmetic per step after folding: multiplications and additions, and cos/sin calls."""
        products = sum(len(f) - 1 for f in self.products)
        phases = sum(count_operations(phase_text(self.system.input_atoms[j].phase, self.system.input_atoms[j].offset,
                                                 self.printer, self.input_name)) for j in self.atoms)
        updates = sum(count_operations(" ".join(lines)) for lines in self.updates)
        return {"arithmetic": products + phases + updates, "transcendental": len(self.atoms)}


def c_string(text: str) -> str:
    """A C/C++ string literal for any text: printable ASCII kept, '?' escaped (no trigraphs), everything
    else (quotes, backslashes, control and non-ASCII bytes of the UTF-8 encoding) as 3-digit octal."""
    out = []
    for byte in text.encode("utf-8"):
        ch = chr(byte)
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch == "?":
            out.append("\\?")
        elif 0x20 <= byte < 0x7F:
            out.append(ch)
        else:
            out.append(f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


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
    locals_ = []
    for i, state in enumerate(system.initial_states):
        if i in needs_poly:
            locals_.append({"name": f"s{i}", "value": f"x0[{i}]", "text": state.name})
        if i in needs_cos:
            locals_.append({"name": f"c{i}", "value": f"{function_name('cos')}(x0[{i}])", "text": f"cos({state.name})"})
        if i in needs_sin:
            locals_.append({"name": f"n{i}", "value": f"{function_name('sin')}(x0[{i}])", "text": f"sin({state.name})"})
    values = []
    for factors in system.initial_factors:
        parts = []
        for i, j in factors:
            state = system.initial_states[i]
            key = state.needed[j]
            if state.is_angle:
                parts += [printer.power(f"c{i}", key[0])] if key[0] else []
                parts += [printer.power(f"n{i}", key[1])] if key[1] else []
            else:
                parts.append(printer.power(f"s{i}", key[0]))
        values.append(" * ".join(parts) if parts else printer.literal(1.0))
    return locals_, values


def context(system: MomentSystem, printer: TermPrinter, scalar: str, function_name) -> dict:
    """Template data shared by the C and C++ templates; `function_name(kind)` spells cos/sin."""
    layout = StepLayout(system, printer)
    initial_locals, initial_values = point_start(system, printer, function_name)
    return {
        "system": system,
        "stamp": stamp(system),
        "description": comment_lines(system.description, 96),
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
        "loaded_moments": layout.moments,
        "loaded_inputs": layout.inputs,
        "atoms": [{"name": printer.atom(j), "value": layout.atom_value(j, function_name),
                   "text": comment_lines(system.input_atoms[j].text)[0]} for j in layout.atoms],
        "products": [{"name": f"p{k}", "value": layout.product_value(f)} for f, k in layout.products.items()],
        "updates": [{"index": k, "text": comment_lines(name)[0], "lines": lines}
                    for k, (name, lines) in enumerate(zip(system.moments, layout.updates))],
        "initial_locals": initial_locals,
        "initial_values": initial_values,
        "uses_math": bool(layout.atoms) or any(s.is_angle for s in system.initial_states),
        "operations": layout.operations(),
    }
