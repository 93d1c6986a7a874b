"""Taylor truncations of an approximate closure: cos and sin of the random part of an angle's increment.

An angle driven by a random polynomial state (the pendulum's theta: theta + dt*omega, a bicycle's heading
theta + dt*v*tan(delta)/L with a random speed v) has no finite exact closure: cos(theta + dt*omega) =
cos(theta) cos(dt*omega) - sin(theta) sin(dt*omega), and cos(dt*omega) is no polynomial in omega. With an
approximate closure (`closure:` in the spec, order K) the lift writes cos(r) and sin(r) of that random
increment r as their Taylor polynomials of degree N = min(K, 2) about r = 0,

    cos(r) ~ sum_{j even <= N} (-1)^(j/2) r^j / j!,    sin(r) ~ sum_{j odd <= N} (-1)^((j-1)/2) r^j / j!,

whose remainder is below |r|^(N+1) / (N+1)!: small for the per-step increments of a discrete model. The
angle itself stays exact (its cos/sin are lifted), and the polynomial system is then closed as the method
says. Takes the increment (a SymPy expression of non-angle states, inputs, parameters) and the degree; gives
the pair of polynomials and the label the IR carries (`LiftedSystem.truncations`).
"""
from __future__ import annotations

from typing import Iterable, Tuple

import sympy


# The Taylor degree: the closure's order, at most MAX_DEGREE. Each degree multiplies the terms of every
# power of the angle's update that TreeRing expands (the pendulum at closure order 4: degree 4 takes over a
# minute, 3 about 13 s, 2 about 5 s of CPU), while the remainder |r|^3/6 of a per-step increment
# r = dt*omega ~ 0.05 is ~2e-5 of r.
MAX_DEGREE = 2


def increment_degree(order: int) -> int:
    return min(order, MAX_DEGREE)


def is_increment_term(term: sympy.Expr, random_symbols: Iterable[sympy.Symbol], angles, states) -> bool:
    """Whether a term of a cos/sin argument is part of a random increment the truncation expands: it reads
    random polynomial states (no angle, no disturbance) and is a polynomial in them."""
    names = [s.name for s in random_symbols]
    return bool(names) and all(n in states and n not in angles for n in names) and term.is_polynomial(
        *random_symbols)


def taylor_pair(increment: sympy.Expr, degree: int) -> Tuple[sympy.Expr, sympy.Expr]:
    """(cos(increment), sin(increment)) as Taylor polynomials of `degree` about 0."""
    cos_part, sin_part = sympy.Integer(0), sympy.Integer(0)
    for j in range(degree + 1):
        term = increment ** j / sympy.factorial(j)
        if j % 2 == 0:
            cos_part += (-1) ** (j // 2) * term
        else:
            sin_part += (-1) ** ((j - 1) // 2) * term
    return sympy.expand(cos_part), sympy.expand(sin_part)


def truncation_label(increment: sympy.Expr, degree: int, where: str) -> str:
    shown = str(increment).replace("**", "^")
    return (f"cos/sin({shown}) in {where}: Taylor polynomials of degree {degree} in the random increment "
            f"about 0 (remainder below |increment|^{degree + 1}/{degree + 1}!)")
