"""Why a model has no finite moment closure: degree weights that its updates cannot satisfy.

If every lifted variable i can be given a weight d_i >= 1 such that each monomial prod x_j^a_j of its update
has sum_j a_j d_j <= d_i, the weighted degree of a moment never grows, so TreeRing closes. When the weights
must grow without bound (x' = x^2, or x' = x - x*y with y feeding back), the monomial that forces the growth
explains why the basis keeps growing. Vanishing disturbance moments can still cut such a chain (x' = x*y with
y' = y*w, E[w] = 0, closes), so the witness explains growth that TreeRing has observed; it decides nothing alone.
"""
from __future__ import annotations

from typing import Optional, Tuple

from .lift import LiftedSystem


def growth_witness(system: LiftedSystem) -> Optional[Tuple[int, Tuple[int, ...]]]:
    """(lifted variable, state part of one monomial of its update) that raises the weighted degree each
    round, or None when degree weights exist (then the closure is finite)."""
    return _witness(len(system.variables), system.updates)


def sde_growth_witness(sde) -> Optional[Tuple[int, Tuple[int, ...]]]:
    """The same for an SDE (a LiftedSDE): the generator takes x^a to terms x^(a - e_i) f_i of the drift and
    x^(a - e_i - e_j) g_i g_j of the diffusion, so the weights must bound f_i like an update and g_i^2 like
    an update of twice the weight; f_i + sum_k g_ik^2 stands for both."""
    updates = []
    for drift, diffusion in zip(sde.drift, sde.diffusion):
        pseudo = drift
        for g in diffusion:
            pseudo = pseudo + g * g
        updates.append(pseudo)
    return _witness(len(sde.lifted.variables), updates)


def coefficient_growth_witness(n: int, drifts, diffusions) -> Optional[Tuple[int, Tuple[int, ...]]]:
    """The witness over the drift and diffusion of each of n lifted variables (an angle's cos and sin with their
    own Ito coefficients: algebra/closure_sde.lifted_coefficients), which sees the growth an angle driven by a
    random state makes (d cos(theta) = -sin(theta) v dt). The generator takes x^a to x^(a - e_i) f_i and
    x^(a - e_i - e_j) g_i g_j, so weights with every monomial of f_i and of each g_i at most d_i keep the weighted
    degree: the pseudo-update of x_i holds each monomial of both once (coefficient 1, so none cancels)."""
    updates = []
    for drift, diffusion in zip(drifts, diffusions):
        ring = drift.ring
        monomials = {m for p in (drift,) + tuple(diffusion) for m in p.itermonoms()}
        updates.append(ring.from_dict({m: 1 for m in monomials}) if monomials else ring.zero)
    return _witness(n, updates)


def _witness(n: int, updates) -> Optional[Tuple[int, Tuple[int, ...]]]:
    monomials = []
    for update in updates:
        monomials.append([tuple((j, m[j]) for j in range(n) if m[j]) for m in update.itermonoms()])
    weights = [1] * n
    culprit = None
    for _ in range(n + 2):     # without a growing cycle the weights settle within n rounds (longest paths)
        changed = False
        for i, terms in enumerate(monomials):
            for term in terms:
                weight = sum(e * weights[j] for j, e in term)
                if weight > weights[i]:
                    weights[i] = weight
                    changed = True
                    culprit = (i, term)
        if not changed:
            return None
    i, term = culprit
    exponents = [0] * n
    for j, e in term:
        exponents[j] = e
    return i, tuple(exponents)
