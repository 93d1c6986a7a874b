"""The step's run-time coefficients folded per moment: one coefficient per (update, moment product).

Takes `RuntimeParameters` whose updates read computed atoms (issue 24: tan(delta), E[cos(v w/L)], the merged
sums of law moments); gives the same with every term group that multiplies one moment product (`Term.factors`)
by run-time atoms replaced by a single term `1.0 * c * moments`, where c is a *folded* computed atom: the
group's sum of coefficient x atom products (0.0010075*v^3*sin(v*tan(delta)/27)*E[cos(v/27*w_steer)] -
...), computed once per step by the step program and shared by every update whose group has the same sum.

Why: with constant inputs the step of the same spec with the inputs written in (the frozen step) multiplies
each moment once by one number. Run-time atoms left in the terms cost a multiplication per atom per term
(the bicycle's raw step read 2641 multiplications against the frozen 589); folded, the step does the frozen
step's arithmetic and the coefficient program does the rest once (treeringc's cost rule: nothing is
recomputed per term). bench/bench_runtime_coefficients.py measures it.

A folded atom is not checked itself: it is a polynomial of inputs, prepared atoms and the computed atoms
it `reads`, which the step computes and checks first (their codes and texts are unchanged). Every printer
reads it as any computed atom (a local of the step program); treeringc.backends.shared.c_coefficients
closes the atoms a part reads over `reads`.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Callable, Dict, List, Tuple

import sympy

from .parameters import RuntimeParameters, exact_or_float
from .types import InputAtom, Term


def fold_step(parameters: RuntimeParameters) -> RuntimeParameters:
    """`parameters` with each update's run-time coefficient groups folded (see the module docstring); as it
    is when no term reads a computed atom."""
    atoms = list(parameters.input_atoms)
    if not any(atom.kind == "computed" for atom in atoms):
        return parameters
    locals_ = dict(parameters.step_inputs)
    step_inputs = list(parameters.step_inputs)
    earlier: Dict[str, sympy.Symbol] = {}          # a computed atom's output -> the symbol standing for it

    def symbol(j: int) -> sympy.Expr:
        """Atom j inside a folded coefficient: an input, a prepared atom or an earlier output by symbol."""
        atom = atoms[j]
        if atom.kind == "input":
            return locals_[f"u{atom.phase[0][0]}"]
        if atom.kind == "computed":
            if atom.output not in earlier:     # (a Dummy with assumptions costs a fact deduction: made once)
                earlier[atom.output] = sympy.Dummy(atom.output, real=True)
            return earlier[atom.output]
        if atom.stage == "prepare":
            if f"a{j}" not in locals_:
                locals_[f"a{j}"] = sympy.Dummy(f"a{j}", real=True)
                step_inputs.append((f"a{j}", locals_[f"a{j}"]))
            return locals_[f"a{j}"]
        phase = sympy.Add(*[exact_or_float(c) * locals_[f"u{i}"] * (1 if s is None else symbol(s))
                            for (i, c), s in zip(atom.phase, atom.scales or (None,) * len(atom.phase))])
        phase += exact_or_float(atom.offset) + (0 if atom.offset_atom is None else symbol(atom.offset_atom))
        return getattr(sympy, atom.kind)(phase)

    folded: Dict[sympy.Expr, int] = {}
    values: List[Tuple[str, sympy.Expr]] = []
    n_computed = len(parameters.computed)
    outcomes: Dict[tuple, tuple] = {}          # a group's members -> (sign, folded atom), () for 0

    monomials: Dict[Tuple[int, ...], sympy.Expr] = {}

    def monomial(powers: Tuple[int, ...]) -> sympy.Expr:
        found = monomials.get(powers)
        if found is None:
            found = monomials[powers] = sympy.Mul(*[symbol(j) ** p for j, p in enumerate(powers) if p])
        return found

    def coefficient_sum(members: List[Term]) -> sympy.Expr:
        return sympy.Add(*[exact_or_float(t.coefficient) * monomial(t.input_powers) for t in members])

    groups_of_updates = [_groups(terms) for terms in parameters.updates]
    by_terms = _terms_decide(groups_of_updates, monomial)
    by_terms_folded: Dict[frozenset, int] = {}     # (used when by_terms) a folded sum's terms -> its atom

    def fold_group(members: List[Term]) -> tuple:
        """(sign, folded atom) of a group's coefficient sum, () when it is 0."""
        if by_terms:
            # the sum's terms are its value (see _terms_decide): compared as plain (coefficient, powers) pairs,
            # SymPy builds only the sums folded, neither the others nor any negation
            terms = frozenset((t.coefficient, t.input_powers) for t in members)
            if terms in by_terms_folded:
                return (1.0, by_terms_folded[terms])
            negated = frozenset((-c, powers) for c, powers in terms)
            if negated in by_terms_folded:
                return (-1.0, by_terms_folded[negated])
            value = coefficient_sum(members)
            by_terms_folded[terms] = folded[value] = len(atoms)
            values.append((f"b{n_computed + len(values)}", value))
            atoms.append(_folded_atom(atoms, members, values[-1][0]))
            return (1.0, folded[value])
        value = coefficient_sum(members)
        if value == 0:
            return ()
        if value not in folded and -value in folded:
            # the negative of a coefficient already folded: the term subtracts it (exact), one atom fewer
            # for the step program to compute and the step to read
            return (-1.0, folded[-value])
        if value not in folded:
            folded[value] = len(atoms)
            values.append((f"b{n_computed + len(values)}", value))
            atoms.append(_folded_atom(atoms, members, values[-1][0]))
        return (1.0, folded[value])

    updates = []
    for groups in groups_of_updates:
        result = []
        for factors, members in groups.items():
            if not _folds(members):
                result += members
                continue
            # the same members give the same value and, once decided, the same outcome (a value once folded
            # stays folded; one whose negative was folded is never folded itself): SymPy builds and compares
            # each distinct group once (the random-speed bicycle: 6238 groups, 808 distinct values)
            key = tuple((t.coefficient, t.input_powers) for t in members)
            outcome = outcomes.get(key)
            if outcome is None:
                outcome = outcomes[key] = fold_group(members)
            if outcome:
                result.append(Term(outcome[0], _unit(outcome[1]), factors))
        updates.append(result)
    if not folded:
        return parameters
    n_atoms = len(atoms)
    padded: Dict[Tuple[int, ...], Tuple[int, ...]] = {}      # (one tuple per distinct powers: ~800 atoms long)

    def pad(powers: Tuple[int, ...]) -> Tuple[int, ...]:
        found = padded.get(powers)
        if found is None:
            found = padded[powers] = powers + (0,) * (n_atoms - len(powers))
        return found

    updates = tuple(tuple(Term(t.coefficient, pad(t.input_powers), t.factors) for t in terms) for terms in updates)
    return replace(parameters, input_atoms=tuple(atoms), updates=updates, step_inputs=tuple(step_inputs),
                   computed=parameters.computed + tuple(values),
                   earlier=tuple((symbol_, name) for name, symbol_ in earlier.items()))


def _groups(terms: Tuple[Term, ...]) -> Dict[Tuple[int, ...], List[Term]]:
    """An update's terms by the moment product they multiply, in first-seen order."""
    groups: Dict[Tuple[int, ...], List[Term]] = {}
    for term in terms:
        groups.setdefault(term.factors, []).append(term)
    return groups


def _folds(members: List[Term]) -> bool:
    """Whether a term group is folded: it reads run-time atoms, and is more than one atom times its moments."""
    return any(any(t.input_powers) for t in members) and not _single_atom(members)


def _terms_decide(groups_of_updates, monomial: Callable[[Tuple[int, ...]], sympy.Expr]) -> bool:
    """Whether every folded group's coefficient sum, as SymPy forms it, has exactly the group's terms
    coefficient * monomial as its terms: no coefficient is 0, no two terms of a group have the same powers, and
    each power tuple's monomial is a product of atoms with coefficient 1 that no other power tuple gives
    (an atom such as sin(-x) = -sin(x), or two atoms of one value, would merge or cancel terms). Then two sums
    are equal exactly when their sets of (coefficient, powers) are, and a sum is the negative of another exactly
    when its set is the other's with every coefficient negated (exact_or_float commutes with the sign)."""
    owner: Dict[sympy.Expr, Tuple[int, ...]] = {}
    for groups in groups_of_updates:
        for members in groups.values():
            if not _folds(members):
                continue
            if len({t.input_powers for t in members}) < len(members):
                return False
            for t in members:
                if t.coefficient == 0:
                    return False
                coefficient, rest = monomial(t.input_powers).as_coeff_Mul()
                if coefficient != 1 or owner.setdefault(rest, t.input_powers) != t.input_powers:
                    return False
    return True


def _single_atom(members: List[Term]) -> bool:
    """A lone term 1.0 * atom * moments already multiplies its moments by one run-time number."""
    return len(members) == 1 and members[0].coefficient == 1.0 and sum(members[0].input_powers) == 1


def _unit(j: int) -> Tuple[int, ...]:
    return (0,) * j + (1,)


def _folded_atom(atoms: List[InputAtom], members: List[Term], output: str) -> InputAtom:
    """The folded coefficient of a term group: its text as a person writes it, what it depends on."""
    read = sorted({j for t in members for j, p in enumerate(t.input_powers) if p})
    parts = []
    for t in members:
        factors = [_factor_text(atoms[j].text, atoms[j].kind) + ("" if p == 1 else f"^{p}")
                   for j, p in enumerate(t.input_powers) if p]
        magnitude = abs(t.coefficient)
        if magnitude != 1.0:
            factors.insert(0, repr(magnitude)[:-2] if repr(magnitude).endswith(".0") else repr(magnitude))
        parts.append(("-" if t.coefficient < 0 else "+", "*".join(factors)))
    text = ("-" if parts[0][0] == "-" else "") + parts[0][1] + "".join(f" {s} {b}" for s, b in parts[1:])
    if len(parts) > 1 or parts[0][0] == "-":     # a factor of its terms (MomentSystem.terms_text): parenthesised
        text = f"({text})"
    parameters = tuple(sorted({p for j in read for p in atoms[j].parameters}))
    return InputAtom("computed", (), 0.0, text, "step", (), parameters, text, output=output,
                     inputs_read=_inputs_read(atoms, read), folded=True,
                     reads=tuple(j for j in read if atoms[j].kind == "computed"))


def _inputs_read(atoms: List[InputAtom], read: List[int]) -> Tuple[str, ...]:
    """The inputs the atoms `read` depend on, in first-read order (an input atom's text is its name)."""
    names = {atom.phase[0][0]: atom.text for atom in atoms[:max(read) + 1] if atom.kind == "input"}
    found: List[str] = []
    for j in read:
        atom = atoms[j]
        if atom.kind == "computed":
            own = atom.inputs_read
        else:
            own = tuple(names[i] for i, _ in atom.phase if i in names)
        found += [name for name in own if name not in found]
    return tuple(found)


def _factor_text(text: str, kind: str) -> str:
    """An atom's text as a factor: a sum in parentheses."""
    body = text[1:] if text.startswith("-") else text
    return f"({text})" if kind == "computed" and (" + " in body or " - " in body or text.startswith("-")) else text
