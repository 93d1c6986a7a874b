"""Straight-line code for closed-form initial moments: common subexpressions named t0, t1, ... (sympy.cse,
deterministic) and one expression per output, each spelled by the language's SymPy printer."""
from __future__ import annotations

from typing import List, Sequence, Tuple

import sympy


def program_lines(outputs: Sequence[sympy.Expr], printer, prefix: str = "t") -> Tuple[List[Tuple[str, str]], List[str]]:
    """((name, value text) assignments, output texts) computing `outputs`."""
    replacements, reduced = sympy.cse(list(outputs), symbols=sympy.numbered_symbols(prefix), order="canonical")
    assignments = [(str(symbol), printer.doprint(value)) for symbol, value in replacements]
    return assignments, [printer.doprint(value) for value in reduced]
