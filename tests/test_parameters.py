"""Run-time parameters (issue 12): the parameterised propagator against the same spec compiled with the
parameter values substituted as constants, the symbolic closed forms against the numeric moments, errors."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import system_of
from parametric_specs import SPECS, defaults, substituted

STEPS = 100


def draw(text: str, rng) -> dict:
    """Random parameter values around the defaults (each scaled by a factor in [0.7, 1.3], so every law
    stays valid)."""
    return {name: value * rng.uniform(0.7, 1.3) for name, value in defaults(text).items()}


def inputs_for(module, rng):
    return rng.uniform(-1, 1, (STEPS, len(module.INPUTS))) if module.INPUTS else None


def lawless(module, params=None):
    """The declared states without an initial law in the module's spec (they need a point start)."""
    tables = module._law_tables(params) if hasattr(module, "_law_tables") else module._TABLES
    return [state for (states, *_), table in zip(module._LAWS, tables) if table is None for state in states]


def start(module, params=None):
    point = {name: 0.3 for name in lawless(module, params)}
    return module.initial_moments(params=params, **point) if params is not None else module.initial_moments(**point)


def assert_close(actual, expected, rtol=1e-12):
    """Relative error <= rtol at every step and moment, relative to max(|value|, 1% of the largest magnitude
    of that moment over the horizon): a pointwise relative error means nothing where an oscillating moment
    (E[z cos(theta)]) crosses 0, and rounding differences of 1e-16 of its size show up there as 1e-12."""
    scale = np.maximum(np.abs(expected), np.abs(expected).max(axis=0, keepdims=True) * 1e-2)
    error = np.abs(actual - expected) / scale
    assert error.max() <= rtol, f"relative error {error.max():.2e} at {np.unravel_index(error.argmax(), error.shape)}"


@pytest.mark.parametrize("name", sorted(SPECS))
def test_parameterised_equals_substituted_constants(name, compile_python):
    text = SPECS[name]
    parametric = compile_python(text)
    rng = np.random.default_rng(sum(map(ord, name)))
    for draw_number in range(3):
        values = draw(text, rng) if draw_number else defaults(text)
        folded = compile_python(substituted(text, values))
        assert folded.MOMENTS == parametric.MOMENTS
        u = inputs_for(parametric, rng)
        m0 = folded.initial_moments(**{n: 0.3 for n in lawless(folded)})
        p0 = parametric.initial_moments(params=values, **{n: 0.3 for n in lawless(parametric, values)})
        assert_close(p0, m0)
        expected = folded.propagate(m0, STEPS, u) if u is not None else folded.propagate(m0, STEPS)
        actual = (parametric.propagate(m0, STEPS, u, params=values) if u is not None
                  else parametric.propagate(m0, STEPS, params=values))
        assert_close(actual, expected)


# --- the closed forms against the numeric moments the compiler folds -------------------------------------

def _laws():
    import sympy
    from treeringc.laws.distributions import Law
    R = sympy.Rational
    return [
        Law("normal", (("mean", R(1, 3)), ("var", R(1, 4))), None),
        Law("uniform", (("low", R(-1, 5)), ("high", R(7, 10))), None),
        Law("beta", (("alpha", R(2)), ("beta", R(5))), None),
        Law("gamma", (("shape", R(5, 2)), ("scale", R(3, 10))), None),
        Law("gamma", (("shape", R(3)), ("scale", R(1, 5))), None),
        Law("exponential", (("rate", R(4)),), None),
        Law("laplace", (("loc", R(1, 10)), ("scale", R(1, 4))), None),
        Law("discrete", (("values", (R(-1, 10), R(0), R(1, 5))), ("probs", (R(3, 10), R(1, 2), R(1, 5)))), None),
        Law("point", (("value", R(3, 7)),), None),
    ]


@pytest.mark.parametrize("law", _laws(), ids=lambda law: law.describe())
def test_closed_forms_equal_the_folded_moments(law):
    import mpmath
    from fractions import Fraction
    from treeringc.laws.distributions import NoRunTimeClosedForm, mixed_moment, symbolic_mixed_moment
    cases = [(k, ()) for k in range(6)]
    cases += [(k, ((Fraction(1), 1, 0),)) for k in range(4)] + [(k, ((Fraction(3, 2), 0, 1),)) for k in range(4)]
    cases += [(1, ((Fraction(1), 2, 1), (Fraction(2), 0, 1)))]
    checked = 0
    for power, trig in cases:
        try:
            symbolic = symbolic_mixed_moment(law, power, trig)
        except NoRunTimeClosedForm:
            assert law.family in ("beta", "uniform") and trig
            continue
        with mpmath.workdps(50):
            folded = mixed_moment(law, power, trig)
            value = mpmath.mpf(symbolic.evalf(60)) if symbolic != 0 else mpmath.mpf(0)
            assert abs(value - folded) <= mpmath.mpf(10) ** -40 * max(1, abs(folded)), (power, trig, value, folded)
        checked += 1
    assert checked >= 6


def test_closed_forms_against_numerical_integration():
    """E[w^2 cos(f w)] of a gamma law and E[cos(f w)] of a uniform law by scipy quadrature."""
    import sympy
    from scipy import integrate, stats
    from treeringc.laws.distributions import Law, symbolic_mixed_moment
    from treeringc.frontend.expr import Parameter
    k, sc, f, h = Parameter("k"), Parameter("sc"), Parameter("f"), Parameter("h")
    gamma = symbolic_mixed_moment(Law("gamma", (("shape", k), ("scale", sc)), None), 2, ((f, 1, 0),))
    uniform = symbolic_mixed_moment(Law("uniform", (("low", -h), ("high", 2 * h)), None), 0, ((f, 0, 2),))
    for shape, scale, freq in [(2.5, 0.2, 1.5), (0.7, 1.3, 0.4)]:
        exact = float(gamma.subs({k: shape, sc: scale, f: freq}))
        law = stats.gamma(shape, scale=scale)
        numeric = integrate.quad(lambda w: w**2 * np.cos(freq * w) * law.pdf(w), 0, np.inf, limit=200)[0]
        assert abs(exact - numeric) <= 1e-9 * abs(numeric)
        half = scale
        exact = float(uniform.subs({h: half, f: freq}))
        numeric = integrate.quad(lambda w: np.sin(freq * w) ** 2 / (3 * half), -half, 2 * half)[0]
        assert abs(exact - numeric) <= 1e-12


# --- the basis is generic in the parameters, structural zeros stay -----------------------------------

def test_basis_does_not_depend_on_a_default_of_zero():
    base = "treeringc: 1\nname: g\nparameters: {c: C}\nstates:\n  x: x + c*y + w\n  y: y + w\n" \
           "disturbances:\n  w: {dist: normal, std: 1}\nmoments: [x]\n"
    zero, one = system_of(base.replace("C", "0")), system_of(base.replace("C", "1"))
    assert zero.moments == one.moments and "y" in ",".join(zero.moments)
    folded = system_of(base.replace("parameters: {c: C}", "constants: {c: 0}"))
    assert len(folded.moments) < len(zero.moments)     # folding a constant 0 does prune


def test_a_fixed_zero_centre_keeps_odd_moments_zero():
    text = ("treeringc: 1\nname: z\nparameters: {s: 0.5}\nstates:\n  x: x + w\ndisturbances:\n"
            "  w: {dist: normal, mean: 0, std: s}\nmoments: [x, x^2, x^3, x^4]\n")
    system = system_of(text)
    texts = [system.input_atoms[j].text for j in system.prepared_atoms]
    assert texts == ["E[w^2]", "E[w^4]"]
    shifted = system_of(text.replace("mean: 0", "mean: s"))
    assert [shifted.input_atoms[j].text for j in shifted.prepared_atoms] == \
        ["E[w]", "E[w^2]", "E[w^3]", "E[w^4]"]


# --- the Python interface ----------------------------------------------------------------------------

def test_parameters_broadcast_with_the_batch_axes(compile_python):
    module = compile_python(SPECS["car"])
    m0 = module.initial_moments()
    u = np.full((20, 1), 0.3)
    sigmas = np.array([0.0, 0.05, 0.2])
    batch = dict(module.DEFAULT_PARAMETERS, sigma_th=sigmas)
    together = module.propagate(m0, 20, u[:, None, :], params=batch)
    assert together.shape == (21, 3, module.N if hasattr(module, "N") else len(module.MOMENTS))
    for i, sigma in enumerate(sigmas):
        alone = module.propagate(m0, 20, u, params=dict(module.DEFAULT_PARAMETERS, sigma_th=sigma))
        np.testing.assert_array_equal(together[:, i], alone)
    starts = module.initial_moments(params=batch)
    assert starts.shape == (3, len(module.MOMENTS))


def test_parameters_are_prepared_once_per_call(compile_python):
    module = compile_python(SPECS["car"])
    calls = []
    prepare = module._prepare
    module._prepare = lambda params: calls.append(1) or prepare(params)
    module.propagate(module.initial_moments(), 50, np.zeros((50, 1)))
    assert len(calls) == 1


def test_defaults_and_names(compile_python):
    module = compile_python(SPECS["car"])
    assert module.PARAMETERS == ("dt", "sigma_th", "sigma_v", "v_max", "phi")
    assert module.DEFAULT_PARAMETERS == {"dt": 0.1, "sigma_th": 0.05, "sigma_v": 0.02, "v_max": 1.2, "phi": 0.01}
    m0 = module.initial_moments()
    np.testing.assert_array_equal(module.step(m0, [0.1]), module.step(m0, [0.1], module.DEFAULT_PARAMETERS))


@pytest.mark.parametrize("params, message", [
    ({"dt": 0.1}, "missing parameters"),
    ({"nope": 1.0}, "unknown parameters ['nope']"),
    ("dt=0.1", "must be a mapping"),
    ({"sigma_th": np.nan}, "parameter 'sigma_th' must be finite"),
    ({"sigma_th": -0.1}, "parameter 'sigma_th': 'std' of the initial value of 'theta' (normal) must be >= 0"),
    ({"v_max": 0.5}, "parameter 'v_max': the initial value of 'v' (uniform) needs low < high"),
])
def test_bad_parameters_are_value_errors_naming_the_parameter(params, message, compile_python):
    module = compile_python(SPECS["car"])
    if isinstance(params, dict) and message != "missing parameters" and "nope" not in params:
        params = dict(module.DEFAULT_PARAMETERS, **params)
    elif isinstance(params, dict) and "nope" in params:
        params = dict(module.DEFAULT_PARAMETERS, **params)
    m0 = np.zeros(len(module.MOMENTS))
    for call in (lambda: module.step(m0, [0.0], params), lambda: module.propagate(m0, 3, np.zeros((3, 1)), params),
                 lambda: module.initial_moments(params=params)):
        with pytest.raises(ValueError, match=None) as info:
            call()
        assert message in str(info.value)


def test_discrete_probabilities_are_checked_at_run_time(compile_python):
    module = compile_python(SPECS["families"])
    params = dict(module.DEFAULT_PARAMETERS, p=0.7)
    with pytest.raises(ValueError, match="parameter 'p': the probabilities of disturbance 'w_d'"):
        module.step(module.initial_moments(), params=params)


@pytest.mark.parametrize("states, laws, message", [
    ("  x: x + cos(th)\n  th: th + n*th + w\n", "  w: {dist: normal, std: 1}\n", "multiplied by the parameter"),
    ("  x: x + cos(th)\n  th: th + w\n", "  w: {dist: beta, alpha: n, beta: 2}\n",
     "beta law of disturbance 'w': the characteristic function of a beta law has no elementary closed form"),
    # E[w^k cos(...)] of a parametric uniform: built for k <= 8 (issue 24), refused above
    ("  x: x + w^9*cos(th + w)\n  th: th + w\n", "  w: {dist: uniform, low: 0, high: n}\n",
     "uniform law of disturbance 'w'"),
])
def test_unsupported_parameters_are_compile_errors(states, laws, message, tmp_path):
    import subprocess
    import sys
    text = f"treeringc: 1\nname: bad\nparameters: {{n: 2}}\nstates:\n{states}disturbances:\n{laws}moments: [x]\n"
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    run = subprocess.run([sys.executable, "-m", "treeringc.cli", "compile", str(path), "-o", str(tmp_path)],
                         capture_output=True, text=True)
    assert run.returncode == 2, run.stderr
    assert message in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "bad.py").exists()


def test_a_refused_runtime_moment_stops_the_compile_before_any_central_moment(monkeypatch):
    """A spec with a run-time moment that has no closed form (w^9 cos(w) of a parametric uniform) is refused
    before the central moments of the powers below it are expanded: those took 17 CPU-seconds (w^8: 6 s),
    and under load the compile ran into the 60 s budget and reported that instead of the refusal."""
    from treeringc.errors import SpecError
    from treeringc.laws import moment_values
    from treeringc.pipeline import Options
    expanded = []
    central = moment_values.symbolic_central_mixed_moment
    monkeypatch.setattr(moment_values, "symbolic_central_mixed_moment",
                        lambda law, power, trig=(): expanded.append((power, trig)) or central(law, power, trig))
    text = ("treeringc: 1\nname: bad\nparameters: {n: 2}\nstates:\n  x: x + w^9*cos(th + w)\n  th: th + w\n"
            "disturbances:\n  w: {dist: uniform, low: 0, high: n}\nmoments: [x]\n")
    with pytest.raises(SpecError, match=r"uniform law of disturbance 'w'.*k <= 8 \(here k = 9\)"):
        system_of(text, Options(central=True))
    assert not [(power, trig) for power, trig in expanded if power and trig], expanded


# --- floating point: run-time closed forms at tiny and large spreads ---------------------------------

@pytest.mark.parametrize("family, law, laws_at", [
    ("normal", "{dist: normal, mean: 0, std: s}", lambda v: ("normal", (("mean", 0), ("var", v * v)))),
    ("discrete", "{dist: discrete, values: [0, s], probs: [0.5, 0.5]}",
     lambda v: ("discrete", (("values", (0, v)), ("probs", (0.5, 0.5))))),
    ("point", "{dist: point, value: s}", lambda v: ("point", (("value", v),))),
])
def test_trigonometric_coefficients_keep_their_digits_at_small_spreads(family, law, laws_at, compile_python):
    """E[cos(w)], E[cos(w)^2], E[sin(w)^2] evaluated by the generated code against 50-digit values, for spreads
    from 1e-6 to 3: 1 - cos and 1 - exp cancel in the naive closed forms (1/2 - exp(-2 s^2)/2 loses all its
    digits at s = 1e-8); the printed forms (expm1, sin^2) keep them."""
    import sympy
    from fractions import Fraction
    from treeringc.laws.distributions import Law, mixed_moment
    text = (f"treeringc: 1\nname: tiny\nparameters: {{s: 0.1}}\nstates:\n  x: x + cos(th)\n  th: th + w\n"
            f"disturbances:\n  w: {law}\nmoments: [x, x^2]\n")
    module = compile_python(text)
    wanted = {"E[cos(w)]": (1, 0), "E[cos(w)^2]": (2, 0), "E[sin(w)^2]": (0, 2)}
    checked = 0
    for spread in (1e-6, 1e-4, 1e-2, 0.3, 3.0):
        prepared = module._prepare({"s": spread})
        name, params = laws_at(sympy.Rational(spread))
        reference = Law(name, tuple((k, tuple(sympy.Rational(x) for x in v) if isinstance(v, tuple)
                                     else sympy.Rational(v)) for k, v in params), None)
        for text_, value in zip(module._PREPARED_TEXT, prepared):
            if text_ not in wanted:
                continue
            m, n = wanted[text_]
            exact = float(mixed_moment(reference, 0, ((Fraction(1), m, n),)))
            assert abs(float(value) - exact) <= 1e-14 * abs(exact), (spread, text_, float(value), exact)
            checked += 1
    assert checked >= 10


def test_verify_takes_parameters(tmp_path):
    """`treeringc verify --param`: the module runs at the values, the simulation sees them as numbers."""
    import subprocess
    import sys
    path = tmp_path / "car.yaml"
    path.write_text(SPECS["misc"])
    inputs = tmp_path / "u.csv"
    inputs.write_text("u\n" + "\n".join(str(0.1 * k) for k in range(10)) + "\n")
    base = [sys.executable, "-m", "treeringc.cli", "verify", str(path), "--inputs", str(inputs), "--samples", "4000"]
    good = subprocess.run(base + ["--param", "tau=3", "--param", "c=-0.3"], capture_output=True, text=True)
    assert good.returncode == 0, good.stdout + good.stderr
    assert "PASS" in good.stdout
    bad = subprocess.run(base + ["--param", "r=-1"], capture_output=True, text=True)
    assert bad.returncode == 2 and "parameter 'r'" in bad.stderr and "Traceback" not in bad.stderr
    unknown = subprocess.run(base + ["--param", "rr=1"], capture_output=True, text=True)
    assert unknown.returncode == 2 and "did you mean 'r'" in unknown.stderr


def test_verify_catches_moments_at_other_parameter_values():
    """verify.run with the simulation at r = 1.5 and moments computed at the default r = 3 fails."""
    from treeringc.tools import verify
    from treeringc.tools.simulate import Scenario
    from conftest import load_spec_text, build_system
    spec = load_spec_text(SPECS["misc"].encode(), "misc.yaml")
    system = build_system(spec)
    module = verify.load_module(verify.generated_source(system), system.name)
    scenario = Scenario(10, np.full((10, 1), 0.2), (), (("tau", 2.0), ("r", 1.5), ("c", 0.2), ("g", 0.5)))
    assert verify.run(spec, system, scenario, 4000, 1).passed
    propagate = module.propagate
    module.propagate = lambda m0, steps, inputs, params: propagate(m0, steps, inputs, params=dict(params, r=3.0))
    assert not verify.run(spec, system, scenario, 4000, 1, module=module).passed
