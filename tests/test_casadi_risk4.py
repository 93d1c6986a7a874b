"""The order-4 risk bounds (issue 26: 'markov4', 'moment4', 'best') of the CasADi module, for a constraint compiled
with `order: 4`, against the numpy module's `risk` (itself checked against enumeration, Monte Carlo, a linear
program and a grid in test_risk_bounds.py): equal to 1e-12 at every step of a trajectory, in raw and central
coordinates, through numbers (DM), SX and MX; CasADi's derivatives against central finite differences of the
numpy module, with finite Hessians; inconsistent moments a ValueError as numbers and NaN as symbols; the errors
naming `order: 4` for an order-2 constraint; and IPOPT solving with a bound as an inequality constraint."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import import_generated, system_of
from test_risk_bounds import CONTINUOUS, COORDINATES, ORDER4
from treeringc.pipeline import Options

ca = pytest.importorskip("casadi")   # CI installs the casadi extra: there this never skips

STEPS = 30
TOL = 1e-12
# test_risk_bounds.py's continuous system (normal and uniform disturbances), with an order-2 constraint beside
SPEC = CONTINUOUS.replace("name: lin4", "name: lin4c") + '  plain: {violated_if: "pos > c", args: [c]}\n'
ARGS = {"a": 1.0, "b": 0.3, "c": 2.5}
_made: dict = {}


def modules(central, tmp_path_factory, spec=SPEC):
    """(casadi module, numpy module, the numpy trajectory over STEPS) of the spec, made once per session."""
    key = (central, spec)
    if key not in _made:
        directory = tmp_path_factory.mktemp("casadi_risk4")
        path = directory / "lin4c.yaml"
        path.write_text(spec)
        system = system_of(path, Options(central=central))
        nm = import_generated(system, directory)
        _made[key] = (import_generated(system, directory, "casadi"), nm, nm.propagate(nm.initial_moments(), STEPS))
    return _made[key]


@pytest.mark.parametrize("central", COORDINATES)
@pytest.mark.parametrize("method", ORDER4)
def test_risk_equals_the_numpy_module_through_dm_sx_and_mx(method, central, tmp_path_factory):
    cm, nm, trajectory = modules(central, tmp_path_factory)
    # the CasADi trajectory from its own propagate (equal to numpy's: test_casadi_backend.py)
    columns = np.array(cm.propagate(cm.initial_moments(), STEPS))
    expected = np.array([[nm.risk(m, "quad", method, **dict(ARGS, c=c)) for c in (0.5, 2.5, 6.0)]
                         for m in trajectory])
    assert np.mean((expected > 1e-6) & (expected < 0.99)) > 0.3     # most bounds neither trivial nor saturated
    for kind in (ca.SX, ca.MX):
        m, c = kind.sym("m", cm.N_MOMENTS), kind.sym("c")
        function = ca.Function("risk", [m, c], [cm.risk(m, "quad", method, **dict(ARGS, c=c))])
        actual = np.array([[float(function(columns[:, k], c)) for c in (0.5, 2.5, 6.0)] for k in range(STEPS + 1)])
        np.testing.assert_allclose(actual, expected, rtol=0, atol=TOL)
    numbers = [float(cm.risk(columns[:, k], "quad", method, **ARGS)) for k in range(STEPS + 1)]
    np.testing.assert_allclose(numbers, expected[:, 1], rtol=0, atol=TOL)
    mean, var, third, fourth = cm.constraint_central_moments(columns[:, STEPS], "quad", **ARGS)
    assert float(cm.risk_bound(mean, var, method, third, fourth)) == pytest.approx(expected[-1, 1], abs=TOL)


@pytest.mark.parametrize("central", COORDINATES)
@pytest.mark.parametrize("method", ORDER4)
def test_derivatives_equal_finite_differences_and_hessians_are_finite(method, central, tmp_path_factory):
    """d risk / d c (and d / d b) by CasADi's algorithmic differentiation, through the Newton-polished minimiser
    of the Markov bound, against central differences of the numpy module; the Hessian IPOPT would use is
    finite."""
    cm, nm, trajectory = modules(central, tmp_path_factory)
    m, b, c = ca.SX.sym("m", cm.N_MOMENTS), ca.SX.sym("b"), ca.SX.sym("c")
    value = cm.risk(m, "quad", method, a=1.0, b=b, c=c)
    derivatives = ca.Function("d", [m, b, c], [ca.gradient(value, ca.vertcat(b, c)),
                                               ca.hessian(value, ca.vertcat(b, c))[0]])
    h = 1e-6
    for k in (5, 15, STEPS):
        for bv, cv in ((0.3, 0.8), (0.3, 2.5), (-0.2, 4.0)):
            gradient, hessian = (np.array(x) for x in derivatives(trajectory[k], bv, cv))
            fd = [(nm.risk(trajectory[k], "quad", method, a=1.0, b=bv + h * db, c=cv + h * dc)
                   - nm.risk(trajectory[k], "quad", method, a=1.0, b=bv - h * db, c=cv - h * dc)) / (2 * h)
                  for db, dc in ((1, 0), (0, 1))]
            np.testing.assert_allclose(gradient.ravel(), fd, rtol=1e-5, atol=1e-8)
            assert np.all(np.isfinite(hessian))


def test_inconsistent_moments_are_refused_as_numbers_and_nan_as_symbols(tmp_path_factory):
    cm, nm, _ = modules(True, tmp_path_factory)
    for method in ORDER4:
        with pytest.raises(ValueError, match="inconsistent moments of g"):
            cm.risk_bound(-1.0, 1.0, method, 2.0, 1.5)     # Var mu_4 < Var^3 + mu_3^2: no law has these
        with pytest.raises(ValueError, match="inconsistent moments of g"):
            nm.risk_bound(-1.0, 1.0, method, 2.0, 1.5)     # (numpy's refusal of the same moments)
        t = ca.SX.sym("t")
        symbolic = ca.Function("bound", [t], [cm.risk_bound(-1.0, 1.0, method, t, 1.5)])
        assert np.isnan(float(symbolic(2.0)))
        assert float(symbolic(0.0)) == pytest.approx(float(nm.risk_bound(-1.0, 1.0, method, 0.0, 1.5)), abs=TOL)
    with pytest.raises(ValueError, match="third and fourth central moments"):
        cm.risk_bound(-1.0, 1.0, "markov4")


def test_an_order_2_constraint_is_named_with_the_order_key(tmp_path_factory):
    cm, nm, _ = modules(True, tmp_path_factory)
    m = cm.initial_moments()
    for method in ("markov4", "moment4"):
        with pytest.raises(ValueError, match=r"'plain' has no third and fourth moments.*`order: 4`"):
            cm.risk(m, "plain", method, c=1.0)
    # 'best' of an order-2 constraint is Cantelli, as in numpy
    assert float(cm.risk(m, "plain", "best", c=1.0)) == float(cm.risk(m, "plain", "cantelli", c=1.0))
    assert float(cm.risk(m, "plain", "best", c=1.0)) == pytest.approx(
        nm.risk(nm.initial_moments(), "plain", "best", c=1.0), abs=TOL)
    # a module without any constraint of order 4 has no order-4 methods, and says which key gives them
    order2, _, _ = modules(True, tmp_path_factory, SPEC.replace(", order: 4", ""))
    assert "markov4" not in order2.RISK_METHODS and not hasattr(order2, "constraint_central_moments")
    with pytest.raises(ValueError, match=r"unknown risk method 'markov4'.*`order: 4`"):
        order2.risk(order2.initial_moments(), "quad", "markov4", **ARGS)
    with pytest.raises(ValueError, match=r"unknown risk method 'best'.*`order: 4`"):
        order2.risk_bound(-1.0, 0.5, "best")


@pytest.mark.parametrize("method", ["markov4", "moment4"])
def test_ipopt_takes_an_order_4_bound_as_an_inequality_constraint(method, tmp_path_factory):
    """The smallest threshold c with risk(quad > c) <= 0.05 at the last step: IPOPT's optimum puts the
    numpy module's bound at 0.05, and below Cantelli's threshold (an order-4 bound is sharper)."""
    cm, nm, trajectory = modules(True, tmp_path_factory)
    columns = cm.propagate(cm.initial_moments(), STEPS)
    opti = ca.Opti()
    c = opti.variable()
    opti.minimize(c)
    opti.subject_to(cm.risk(columns[:, STEPS], "quad", method, a=1.0, b=0.3, c=c) <= 0.05)
    # E[g] < 0 for c > 8.2 (where E[g] >= 0 the bound is 1, flat): c kept above it, from a feasible start
    opti.subject_to(opti.bounded(9.0, c, 60.0))
    opti.set_initial(c, 25.0)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    threshold = float(opti.solve().value(c))
    assert nm.risk(trajectory[STEPS], "quad", method, a=1.0, b=0.3, c=threshold) == pytest.approx(0.05, abs=1e-8)
    assert nm.risk(trajectory[STEPS], "quad", "cantelli", a=1.0, b=0.3, c=threshold) > 0.05
