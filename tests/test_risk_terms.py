"""The raw order-4 constraint program's cheaper form (ConstraintMoments.unexpanded, regrouped by
treeringc/backends/shared/risk_terms.by_arguments) against the IR's multiplied-out E[g^3], E[g^4] (`higher`):
the same polynomials of the args, the parameters and the moments, compared at random points (the two are
derived independently: products of g's coefficients per multiset of g's terms, against SymPy's powers of g)."""
import numpy as np
import pytest
import sympy

from conftest import system_of
from test_risk_bounds import DISCRETE
from treeringc.backends.shared.risk_terms import by_arguments
from treeringc.pipeline import Options


def _value(terms, point, moment):
    return sum(float(coefficient.xreplace(point)) * np.prod([moment[i] for i in factors])
               for coefficient, factors in terms)


@pytest.mark.parametrize("central", [pytest.param(False, id="raw"), pytest.param(True, id="central")])
def test_unexpanded_powers_equal_the_multiplied_out_ones(central):
    system = system_of(DISCRETE, Options(central=central))
    (blob,) = [c for c in system.constraints if c.order == 4]
    if central:     # central coordinates keep `higher` (the cheaper route cancels in rounding there)
        assert blob.unexpanded == ()
        return
    assert len(blob.unexpanded) == 2
    rng = np.random.default_rng(3)
    symbols = set(blob.arg_symbols) | {s for c, _ in sum(blob.higher + blob.unexpanded, ()) for s in c.free_symbols}
    for _ in range(5):
        point = {s: sympy.Float(rng.uniform(-1.5, 1.5)) for s in symbols}
        moment = rng.uniform(-1, 1, system.n_moments)
        for multiplied, unexpanded in zip(blob.higher, blob.unexpanded):
            want, got = _value(multiplied, point, moment), _value(unexpanded, point, moment)
            assert abs(got - want) <= 1e-12 * (abs(want) + 1), (got, want)
            # and the printer's regrouping by the args' carriers is the same sum
            total = sympy.Add(*[c * sympy.Symbol(f"m{'_'.join(map(str, f))}") for c, f in unexpanded])
            moments = {sympy.Symbol(f"m{'_'.join(map(str, f))}"): float(np.prod(moment[list(f)]))
                       for _, f in unexpanded}
            regrouped = by_arguments(total, blob.arg_symbols)
            assert regrouped != total
            value = float(regrouped.xreplace(point).xreplace(moments))
            assert abs(value - want) <= 1e-12 * (abs(want) + 1), (value, want)
