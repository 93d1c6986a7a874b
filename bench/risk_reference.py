"""Independent references for the order-4 risk bounds (issue 26), used by bench/bench_risk.py and
tests/test_risk_bounds.py; not a script.

- `moment_problem_lp(mean, var, third, fourth)`: the largest P(g >= 0) over every law with these four moments,
  as a linear programme over the masses of a grid of support points (scipy.optimize.linprog, HiGHS), refined
  around the support of each solution. Restricting the support can only lower the optimum, and the refinement
  moves grid points onto the optimal law's atoms, so it approaches the sharp bound from below.
- `markov4_grid(mean, var, third, fourth)`: min over a < 0 of E[(g - a)^4] / a^4 on a fine logarithmic grid.
Neither uses the closed forms of the generated modules.
"""
from __future__ import annotations

import numpy as np


def _normalised(mean, var, third, fourth):
    """The raw moments 1, E[h], ..., E[h^4] of h = g / -E[g] (mean -1)."""
    lam = -float(mean)
    v, t, q = var / lam ** 2, third / lam ** 3, fourth / lam ** 4
    # raw moments of h = -1 + Y from the central ones of Y
    return np.array([1.0, -1.0, v + 1.0, t - 3.0 * v - 1.0, q - 4.0 * t + 6.0 * v + 1.0])


def moment_problem_lp(mean, var, third, fourth, points: int = 8001, rounds: int = 6) -> float:
    """sup P(g >= 0) over the laws with E[g] = mean < 0, Var[g] = var and central moments third, fourth (scaled by
    -mean): each round solves the LP on the grid, then zooms in around the atoms of its solution (a grid 20 times
    finer each round) and widens the grid when an atom sits at its edge. Tight feasibility tolerances and
    unscaled rows: a loose tolerance on the x^4 row lets the solver hide mass far out."""
    from scipy.optimize import linprog

    s = _normalised(mean, var, third, fourth)
    reach = 4.0 * (1.0 + s[4] ** 0.25)
    coarse = np.linspace(-reach, reach, points)
    grid = np.union1d(coarse, [0.0])
    spacing = coarse[1] - coarse[0]
    value = 0.0
    done = widened = 0
    while done < rounds:
        powers = np.vstack([grid ** k for k in range(5)])
        result = linprog(-(grid >= 0).astype(float), A_eq=powers, b_eq=s, bounds=(0, None), method="highs",
                         options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
        if not result.success:
            if done or widened > 8:
                raise RuntimeError(f"the reference LP failed: {result.message}")
            # no law on this grid has the moments (an atom lies beyond it): widen, and start again
            widened += 1
            reach *= 2.0
            coarse = np.linspace(-reach, reach, points)
            grid = np.union1d(coarse, [0.0])
            spacing = coarse[1] - coarse[0]
            continue
        done += 1
        value = -result.fun
        support = grid[result.x > 1e-13]
        if np.max(np.abs(support)) > 0.9 * reach:     # an atom at the edge: widen
            reach *= 2.0
            coarse = np.linspace(-reach, reach, points)
        pieces = [support, coarse, [0.0]] + [atom + np.linspace(-2 * spacing, 2 * spacing, 81) for atom in support]
        spacing /= 20.0
        grid = np.unique(np.concatenate(pieces))
    return value


def markov4_grid(mean, var, third, fourth, points: int = 400001) -> float:
    """min over a < 0 of E[(g' - a)^4] / a^4 (g' = g / -E[g]) over a logarithmic grid of a."""
    s = _normalised(mean, var, third, fourth)
    a = -np.geomspace(1e-3, 1e4, points)
    # E[(h - a)^4] from the raw moments of h
    numerator = s[4] - 4 * a * s[3] + 6 * a ** 2 * s[2] - 4 * a ** 3 * s[1] + a ** 4
    return float(np.min(numerator / a ** 4))
