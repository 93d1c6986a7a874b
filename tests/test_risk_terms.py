"""The raw order-4 constraint program's cheaper form (ConstraintMoments.unexpanded, regrouped by
treeringc/backends/shared/risk_terms.by_arguments) against the IR's multiplied-out E[g^3], E[g^4] (`higher`):
the same polynomials of the args, the parameters and the moments, compared at random points (the two are
derived independently: products of g's coefficients per multiset of g's terms, against SymPy's powers of g).
And the central programs' regrouping (Horner's form over moment combinations) against the sums it regroups."""
import numpy as np
import pytest
import sympy

from conftest import system_of
from test_risk_bounds import DISCRETE
from treeringc.backends.shared.risk_terms import by_arguments, grouped_sum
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
        _check_regrouping(system, blob, blob.higher + (blob.mean, blob.variance), 12)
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


def _check_regrouping(system, blob, sums, chunk):
    """grouped_sum's parts, lines and text (central coordinates), evaluated, against each sum of `sums` at random
    points."""
    rng = np.random.default_rng(5)
    symbols = set(blob.arg_symbols) | {s for c, _ in sum(sums, ()) for s in c.free_symbols}
    means = dict(blob.means)
    for _ in range(5):
        point = {s: sympy.Float(rng.uniform(-1.5, 1.5)) for s in symbols}
        moment = rng.uniform(-1, 1, system.n_moments)
        for mu, k in means.items():      # a mean symbol is its moment's value
            point[mu] = sympy.Float(moment[k])
        for terms in sums:
            want = _value(terms, point, moment)
            total = sympy.Add(*[c * sympy.Symbol(f"m{'_'.join(map(str, f))}") for c, f in terms])
            moments = {sympy.Symbol(f"m{'_'.join(map(str, f))}"): float(np.prod(moment[list(f)])) for _, f in terms}
            parts, lines, text = grouped_sum("g", total, blob.arg_symbols, chunk)
            assert any(name.startswith("g_w") for name, _ in parts) and "*" in text
            values = {name: float(value.xreplace(point).xreplace(moments)) for name, value in parts}
            for name, line in lines:
                values[name] = eval(line, {}, dict(values))      # the names' sums the printer writes
            value = eval(text, {}, values)
            assert abs(value - want) <= 1e-12 * (abs(want) + 1), (value, want)
