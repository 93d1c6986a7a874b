"""The exact step of a continuous-time spec in central coordinates: the raw flow composed with the conversions.

The central moment ODE is nonlinear in the means (d/dt C[x^2] reads E[x]), so it has no matrix exponential of
its own. The raw moment ODE is linear, dm/dt = A m + b(u), and its flow over dt is the affine map
m' = Phi m + Gamma b(u) (generator.exact_step: Phi in 240-bit fixed point at compile time). The central step is
that flow composed with the conversions, central -> raw -> flow -> raw -> central:

    raw_k(mu, C) = sum binom(alpha, beta) mu^(alpha - beta) C[beta]           (to_raw, exact integers)
    raw'_k       = sum_j Phi_kj raw_j(mu, C) + sum_p Gamma_kp u^p
    mu'_i        = raw'_(e_i)
    C'[alpha]    = sum binom(alpha, beta) (-mu')^(alpha - beta) raw'_beta       (from_raw of the new raw moments)

expanded symbolically into one polynomial map of the central state (mu, C) and the inputs, with the
coefficients at 50 digits. Where the flow translates positions (no update multiplies them), the terms that
carry the large offsets (mu_x^2 in C'[x^2]) cancel: exactly in algebra, and to the exponential's precision
(about 1e-50 of the terms' magnitudes) in these numbers, so they are dropped by TreeRing's CANCELLATION rule
(a coefficient below 1e-35 of the magnitudes that produced it is zero). No step then subtracts large numbers,
and the step is the exact flow: central coordinates of the same raw moments the raw exact step gives.

Inputs that multiply moments in the moment ODE (an input anywhere in a drift does, from the second order on:
d/dt E[x^2] has 2 u E[x] for dx = (u - x) dt) make Phi depend on u, an entire function of it that no
compile-time polynomial holds; the raw form takes that exponential at run time (ir.RuntimeExponential), and
applied to raw moments far from the origin it would cancel again. Such specs are refused in central
coordinates. What would lift it: the run-time exponential in a frame that moves with the means. Over one step
the current means mu0 (of the lifted variables, cos/sin included) are constants, and the raw moments of
delta = x - mu0 obey a linear ODE whose matrix A(mu0, u) has coefficients polynomial in mu0 and u (the
generator in the shifted variables). At the start of the step those moments are the central state itself
(0 for the first order); the run-time Taylor substeps take them over dt; the new means are mu0 + E[delta]
and the new central moments come from the delta-moments by from_raw with the small E[delta], so nothing
large is subtracted. That needs a second generator pass over the shifted ring at compile time and a
run-time exponential whose matrix is built from the means each step.

The basis is the raw ODE's, closed downwards (every sub-monomial of an entry joins it, with its own rows of
the moment ODE), as the central form needs for to_raw/from_raw. It is unreduced, as the raw exact form is.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Dict, List, Tuple

import mpmath

from .central import CentralAlgebra, from_raw_polynomials, sub_indices, to_raw_polynomials
from .dependence import Dependence
from .lift import LiftedSDE, MomentRequest
from .treering import CANCELLATION, Completion, Term, _graded

# a polynomial over (input powers, sorted central-state indices): [value, sum of magnitudes that made it]
Polynomial = Dict[Tuple[Tuple[int, ...], Tuple[int, ...]], List[mpmath.mpf]]


def closed_requests(sde: LiftedSDE, basis) -> LiftedSDE:
    """The SDE with every nonzero sub-monomial of `basis` requested too (None when nothing is missing)."""
    present = set(basis)
    missing = sorted({beta for alpha in basis for beta in sub_indices(alpha) if any(beta) and beta not in present},
                     key=_graded)
    if not missing:
        return None
    location = sde.lifted.requests[0].location
    lifted = replace(sde.lifted, requests=sde.lifted.requests + tuple(MomentRequest(e, location) for e in missing))
    return replace(sde, lifted=lifted)


def _add(target: Polynomial, key, value, magnitude) -> None:
    slot = target.get(key)
    if slot is None:
        target[key] = [value, magnitude]
    else:
        slot[0] += value
        slot[1] += magnitude


def _multiply(left: Polynomial, right: Polynomial, n_inputs: int) -> Polynomial:
    out: Polynomial = {}
    for (p1, f1), (v1, m1) in left.items():
        for (p2, f2), (v2, m2) in right.items():
            key = (tuple(a + b for a, b in zip(p1, p2)), tuple(sorted(f1 + f2)))
            _add(out, key, v1 * v2, m1 * m2)
    return out


def central_exact_step(completion: Completion, dependence: Dependence, n_inputs: int) -> Completion:
    """The central step of the raw exact step `completion` (generator.exact_step over a basis closed
    downwards): terms over the central state, coefficients at 50 digits, cancelled offsets dropped."""
    basis = completion.basis
    algebra = CentralAlgebra(dependence, "unreduced")
    no_inputs = (0,) * n_inputs
    with mpmath.workdps(50):
        one = mpmath.mpf(1)
        # raw_j as polynomials of the central state
        raw: List[Polynomial] = []
        for polynomial in to_raw_polynomials(basis, algebra):
            p: Polynomial = {}
            for coefficient, factors in polynomial:
                _add(p, (no_inputs, tuple(factors)), mpmath.mpf(coefficient), abs(mpmath.mpf(coefficient)))
            raw.append(p)
        # raw'_k = Phi raw + Gamma u^p
        new_raw: List[Polynomial] = []
        for terms in completion.updates:
            p: Polynomial = {}
            for term in terms:
                if not term.factors:
                    _add(p, (term.input_powers, ()), term.coefficient, abs(term.coefficient))
                    continue
                (j,) = term.factors
                for (powers, factors), (value, magnitude) in raw[j].items():
                    _add(p, (tuple(a + b for a, b in zip(powers, term.input_powers)), factors),
                         term.coefficient * value, abs(term.coefficient) * magnitude)
            new_raw.append(p)
        # C'[alpha] = from_raw of the new raw moments; a mean stays raw'_(e_i)
        updates = []
        powers_cache: Dict[Tuple[int, ...], Polynomial] = {}
        for k, polynomial in enumerate(from_raw_polynomials(basis, algebra)):
            total: Polynomial = {}
            for coefficient, factors in polynomial:
                key = tuple(factors)
                product = powers_cache.get(key)
                if product is None:
                    product = {(no_inputs, ()): [one, one]}
                    for f in factors:
                        product = _multiply(product, new_raw[f], n_inputs)
                    powers_cache[key] = product
                for term_key, (value, magnitude) in product.items():
                    _add(total, term_key, coefficient * value, abs(coefficient) * magnitude)
            terms = [Term(+value, powers, factors) for (powers, factors), (value, magnitude) in total.items()
                     if abs(value) > magnitude * CANCELLATION]
            terms.sort(key=lambda t: (t.input_powers, t.factors))
            updates.append(tuple(terms))
    return Completion("unreduced", basis, completion.parents, tuple(updates), (), coordinates="central")
