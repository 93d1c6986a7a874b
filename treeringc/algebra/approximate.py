"""Approximate moment closures (opt-in, `closure:` in the spec): central moments above an order K expressed
through the central moments up to K.

Takes the method and order of the spec's `ClosureDef`, the requested moments (never closed) and the central
algebra (which splits a central moment into independent factors, or finds it structurally zero); gives a
`ClosureRule`, which TreeRing (treeringc/algebra/treering.py, `Shape.approximate`) asks for each product of
moment factors of a term: either None (every factor is kept, or joins the basis as in an exact completion),
or the sum of products of kept factors that replaces it. Every rule is polynomial in the kept central moments,
so the closed step is still a sum of coefficient * product of moments, which every printer renders as today.

- zero (central-moment neglect): C[beta] = 0 for |beta| > K.
- normal (cumulant neglect, MomentClosure.jl's "normal" at order K): every joint cumulant of order > K is 0,
  and C[beta] is the moment of that truncated cumulant series: C[beta] = beta! [t^beta] exp(kappa_K(t)),
  kappa_K(t) = log(1 + sum_{2 <= |a| <= K} C[a] t^a / a!) truncated at total order K. At K = 2 this is
  Isserlis' theorem from the covariance (C[x^4] = 3 C[x^2]^2, odd orders 0).
- lognormal, gamma: their closed moments are rational functions of the kept ones (ratios E[x^2]/E[x]^2),
  which a polynomial step cannot hold; they are refused (treeringc/pipeline.py says why).

The rule is a cache over the exponent tuples it has seen, so that `closed` lists what the completion closed.
"""
from __future__ import annotations

from fractions import Fraction
from math import factorial
from typing import Callable, Dict, Iterable, List, Optional, Tuple

Exponents = Tuple[int, ...]
Expression = Tuple[Tuple[Fraction, Tuple[Exponents, ...]], ...]   # sum of coefficient * product of C[a]
POLYNOMIAL_METHODS = ("zero", "normal")


class ClosureRule:
    """Which central moments an approximate closure replaces, and by what."""

    def __init__(self, method: str, order: int, requested: Iterable[Exponents],
                 central_factors: Callable[[Exponents], Optional[Tuple[Exponents, ...]]]):
        if method not in POLYNOMIAL_METHODS:
            raise ValueError(f"closure method {method!r} is not polynomial")
        self.method, self.order = method, order
        self.requested = frozenset(requested)
        self.central_factors = central_factors
        self._cache: Dict[Exponents, Optional[Expression]] = {}
        self._products: Dict[tuple, Optional[list]] = {}

    def closes(self, exponents: Exponents) -> bool:
        return sum(exponents) > self.order and exponents not in self.requested

    def expression(self, exponents: Exponents) -> Optional[Expression]:
        """C[exponents] as a sum of products of kept central moments (each split into independent factors);
        None when the moment is kept."""
        if not self.closes(exponents):
            return None
        found = self._cache.get(exponents, False)
        if found is False:
            found = self._cache[exponents] = self._derive(exponents)
        return found

    def __call__(self, factors: Tuple[Exponents, ...]) -> Optional[List[Tuple[Fraction, Tuple[Exponents, ...]]]]:
        """A term's moment factors (sorted) replaced: [(multiplier, sorted kept factors)], [] when the product
        closes to 0; None when no factor is closed."""
        if factors in self._products:
            return self._products[factors]
        result = None
        if any(self.closes(f) for f in factors):
            result = [(Fraction(1), ())]
            for f in factors:
                parts = self.expression(f)
                if parts is None:
                    parts = ((Fraction(1), (f,)),)
                result = [(c * d, kept + more) for c, kept in result for d, more in parts]
            merged: Dict[tuple, Fraction] = {}
            for c, kept in result:
                key = tuple(sorted(kept))
                merged[key] = merged.get(key, Fraction(0)) + c
            result = [(c, key) for key, c in merged.items() if c]
        self._products[factors] = result
        return result

    @property
    def closed(self) -> Tuple[Tuple[Exponents, Expression], ...]:
        """Every central moment the completion closed, and its expression, in graded order."""
        items = [(e, x) for e, x in self._cache.items() if x is not None]
        return tuple(sorted(items, key=lambda item: (sum(item[0]), tuple(-v for v in item[0]))))

    def _derive(self, beta: Exponents) -> Expression:
        if self.method == "zero":
            return ()
        merged: Dict[tuple, Fraction] = {}
        for product, c in normal_closure(beta, self.order).items():
            kept: List[Exponents] = []
            for a in product:
                parts = self.central_factors(a)
                if parts is None:       # an independent component of order 1: a structural zero
                    break
                kept += parts
            else:
                key = tuple(sorted(kept))
                merged[key] = merged.get(key, Fraction(0)) + c
        return tuple((c, key) for key, c in sorted(merged.items()) if c)


# --- the cumulant-neglect expression, on truncated power series ------------------------------------------
# A series is {t-exponent: {product of central moments (sorted tuple of exponents): Fraction}}.

def normal_closure(beta: Exponents, order: int) -> Dict[Tuple[Exponents, ...], Fraction]:
    """C[beta] with every cumulant of order > `order` (and every first one) zero, as {product of central
    moments C[a] (2 <= |a| <= order, a <= beta): coefficient}."""
    support = [i for i, e in enumerate(beta) if e]
    bound = tuple(beta[i] for i in support)

    def full(a: Tuple[int, ...]) -> Exponents:
        out = [0] * len(beta)
        for i, e in zip(support, a):
            out[i] = e
        return tuple(out)

    # X = M(t) - 1 truncated at order K
    x_series = {}
    for a in _below(bound):
        if 2 <= sum(a) <= order:
            x_series[a] = {(full(a),): Fraction(1, _multifactorial(a))}
    # kappa_K = log(1 + X), kept to total order K
    kappa: Dict[tuple, Dict[tuple, Fraction]] = {}
    power = {tuple(0 for _ in bound): {(): Fraction(1)}}
    for m in range(1, order // 2 + 1):
        power = _multiply(power, x_series, bound, order)
        _add(kappa, power, Fraction((-1) ** (m + 1), m))
    # exp(kappa_K): the coefficient of t^beta
    total: Dict[tuple, Dict[tuple, Fraction]] = {}
    power = {tuple(0 for _ in bound): {(): Fraction(1)}}
    for m in range(1, sum(bound) // 2 + 1):
        power = _multiply(power, kappa, bound, sum(bound))
        _add(total, power, Fraction(1, factorial(m)))
    scale = _multifactorial(bound)
    return {p: c * scale for p, c in total.get(bound, {}).items() if c}


def _below(bound):
    if not bound:
        yield ()
        return
    for e in range(bound[0] + 1):
        for rest in _below(bound[1:]):
            yield (e,) + rest


def _multifactorial(a) -> int:
    result = 1
    for e in a:
        result *= factorial(e)
    return result


def _multiply(left, right, bound, order):
    out: Dict[tuple, Dict[tuple, Fraction]] = {}
    for ea, pa in left.items():
        for eb, pb in right.items():
            e = tuple(x + y for x, y in zip(ea, eb))
            if sum(e) > order or any(x > b for x, b in zip(e, bound)):
                continue
            slot = out.setdefault(e, {})
            for ka, ca in pa.items():
                for kb, cb in pb.items():
                    k = tuple(sorted(ka + kb))
                    slot[k] = slot.get(k, Fraction(0)) + ca * cb
    return out


def _add(target, series, scale: Fraction) -> None:
    for e, poly in series.items():
        slot = target.setdefault(e, {})
        for k, c in poly.items():
            slot[k] = slot.get(k, Fraction(0)) + c * scale


# --- what the positive-state closures would need -------------------------------------------------------

SIGNED_FAMILIES = ("normal", "laplace")


def negative_state(spec) -> Optional[Tuple[object, str]]:
    """(location, reason) of a state the log-normal and gamma closures cannot describe because it can be
    negative: no initial law, a law or a disturbance in its update with support below 0; None if none found."""
    for state in spec.states:
        law = spec.initial_law_of(state.name)
        if law is None:
            return state.name_location, f"state '{state.name}' has no initial law, so it may start negative"
        if not hasattr(law, "family"):
            return law.location, f"state '{state.name}' starts from a joint normal law, which reaches below 0"
        if _reaches_below_zero(law):
            return law.location, f"state '{state.name}' starts from {law.describe()}, which reaches below 0"
        for name, noise in spec.disturbances:
            if state.update.expr.has(spec.symbol(name)) and _reaches_below_zero(noise):
                return state.update.location, (f"the update of state '{state.name}' reads the disturbance "
                                               f"'{name}' ({noise.describe()}), which reaches below 0")
    return None


def _reaches_below_zero(law) -> bool:
    if law.family in SIGNED_FAMILIES:
        return True
    if law.family == "uniform":
        return bool(law["low"] < 0)
    if law.family == "point":
        return bool(law["value"] < 0)
    if law.family == "discrete":
        return any(bool(v < 0) for v in law["values"])
    return False
