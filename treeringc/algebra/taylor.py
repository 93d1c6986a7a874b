"""Taylor truncations of an approximate closure: cos and sin of the random part of an angle's increment.

An angle driven by a random polynomial state (the pendulum's theta: theta + dt*omega, a bicycle's heading
theta + dt*v*tan(delta)/L with a random speed v) has no finite exact closure: cos(theta + dt*omega) =
cos(theta) cos(dt*omega) - sin(theta) sin(dt*omega), and cos(dt*omega) is no polynomial in omega. With an
approximate closure (`closure:` in the spec, order K) the lift writes cos(r) and sin(r) of that random
increment r as their Taylor polynomials of degree N (`taylor: N`, by default K) about r = 0,

    cos(r) ~ sum_{j even <= N} (-1)^(j/2) r^j / j!,    sin(r) ~ sum_{j odd <= N} (-1)^((j-1)/2) r^j / j!,

whose remainder is below |r|^(N+1) / (N+1)!: small for the per-step increments of a discrete model. The
angle itself stays exact (its cos/sin are lifted), and the polynomial system is then closed as the method
says. Takes the increment (a SymPy expression of non-angle states, inputs, parameters) and the degree; gives
the pair of polynomials and the label the IR carries (`LiftedSystem.truncations`).

An increment of states alone is expanded about its running mean instead (the lift, with algebra/smooth.py:
cos/sin(r(mu)) are derived moments and the polynomials here are taken of the deviation r - r(mu), whose
remainder is of the increment's spread, not its size: `centred_label`); one that reads an input stays about 0,
since its mean would need the step's inputs, which the closure program does not read.
"""
from __future__ import annotations

from typing import Iterable, Tuple

import sympy


def increment_degree(closure) -> int:
    """The Taylor degree: the spec's `taylor: N`, by default the closure's order K. Each degree multiplies the
    terms of every power of the angle's update that TreeRing expands (the pendulum at K = 4: N = 4 takes
    over a minute, 3 about 13 s, 2 about 5 s of CPU), while a low degree's remainder accumulates over the steps
    (the random-speed bicycle at K = 4: N = 2 misses the position variances by up to 4.5 %, N = 4 by 0.4 %,
    within the Monte Carlo's noise; bench/bench_closure.py)."""
    return closure.taylor if closure.taylor is not None else closure.order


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


def centred_label(increment: sympy.Expr, mean_increment: str, degree: int, where: str) -> str:
    shown = str(increment).replace("**", "^")
    return (f"cos/sin({shown}) in {where}: Taylor about the running mean, degree {degree}: cos/sin of the mean "
            f"increment {mean_increment} (derived moments computed from the means before each step) rotated by "
            f"Taylor polynomials of degree {degree} in the deviation of the increment from it (remainder below "
            f"|deviation|^{degree + 1}/{degree + 1}!)")
