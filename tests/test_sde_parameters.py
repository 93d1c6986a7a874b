"""Run-time parameters inside an exactly discretised SDE (issue 24): the moment ODE's matrix A(p) reads them, so
the step is the run-time exponential with the parameters' coefficients prepared once per call. Against closed
forms (geometric Brownian motion), against Van Loan's exponential of the linear SDE (an Ornstein-Uhlenbeck
pair with parameter rates), against the same spec with the numbers written in as constants, in numpy, JAX, C
and C++; and the exponential's error bound, the refusals and the basis report."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import import_generated, system_of
from parametric_specs import substituted
from treeringc.errors import TreeringcError
from treeringc.pipeline import Options

scipy_linalg = pytest.importorskip("scipy.linalg")

RAW, CENTRAL = Options(central=False), Options(central=True)
STEPS = 50
DT = 0.1

# dX = mu X dt + s X dW: E[X_t^k] = x0^k exp(k mu t + k (k - 1) s^2 t / 2)
GBM = """treeringc: 1
name: gbm
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W]
parameters:
  mu: 0.3
  s: 0.4
states:
  x: {drift: mu*x, diffusion: {W: s*x}}
initial:
  x: 1.5
moments: [x, x^2, x^3]
"""
GBM_VALUES = [(0.3, 0.4), (-1.0, 0.2), (2.0, 1.0), (-6.0, 2.5)]

# dX = -k X dt + 0.5 dW1, dY = (X - c Y) dt + s dW2: linear, A(p) reads k and c, the forcing s^2
OU = """treeringc: 1
name: ou2
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W1, W2]
parameters:
  k: 1.2
  c: 0.7
  s: 0.3
states:
  x: {drift: -k*x, diffusion: {W1: 0.5}}
  y: {drift: x - c*y, diffusion: {W2: s}}
initial:
  x: 1.0
  y: -0.5
moments: [{order: 2, of: [x, y]}]
"""


def gbm_exact(mu, s, x0=1.5, steps=STEPS):
    t = DT * np.arange(steps + 1)
    return np.stack([x0 ** k * np.exp(k * mu * t + k * (k - 1) * s * s * t / 2) for k in (1, 2, 3)], axis=-1)


def ou_reference(k, c, s, steps=STEPS):
    """Mean and covariance of the linear SDE dZ = F Z dt + G dW from a point, by Van Loan's exponential."""
    f = np.array([[-k, 0.0], [1.0, -c]])
    g = np.diag([0.5, s])
    block = np.zeros((4, 4))
    block[:2, :2], block[:2, 2:], block[2:, 2:] = -f, g @ g.T, f.T
    v = scipy_linalg.expm(block * DT)
    phi = v[2:, 2:].T
    q = phi @ v[:2, 2:]
    mean, cov = np.array([1.0, -0.5]), np.zeros((2, 2))
    rows = []
    for _ in range(steps + 1):
        rows.append({"x": mean[0], "y": mean[1], "x^2": cov[0, 0] + mean[0] ** 2,
                     "x*y": cov[0, 1] + mean[0] * mean[1], "y^2": cov[1, 1] + mean[1] ** 2})
        mean, cov = phi @ mean, phi @ cov @ phi.T + q
    return rows


def module_of(text, language, tmp_path, options=RAW):
    if language == "jax":
        jax = pytest.importorskip("jax")
        jax.config.update("jax_enable_x64", True)
    return import_generated(system_of(text, options), tmp_path, language)


@pytest.mark.parametrize("language", ["python", "jax"])
def test_gbm_has_the_closed_form_in_python_and_jax(language, tmp_path):
    module = module_of(GBM, language, tmp_path)
    m0 = module.initial_moments(x=1.5)
    for mu, s in GBM_VALUES:
        trajectory = np.asarray(module.propagate(m0, steps=STEPS, params={"mu": mu, "s": s}))
        np.testing.assert_allclose(trajectory, gbm_exact(mu, s), rtol=1e-12, atol=0)
        np.testing.assert_allclose(np.asarray(module.step(m0, params={"mu": mu, "s": s})), gbm_exact(mu, s)[1],
                                   rtol=1e-12, atol=0)
    # parameters with batch axes: each trajectory its own mu, as alone
    mus = np.array([v[0] for v in GBM_VALUES])
    batch = np.asarray(module.propagate(m0, steps=STEPS, params={"mu": mus, "s": 0.4}))
    for j, mu in enumerate(mus):
        np.testing.assert_allclose(batch[:, j], gbm_exact(mu, 0.4), rtol=1e-12, atol=0)


@pytest.mark.slow   # JAX traces and compiles the gradient through the run-time exponential: tens of seconds loaded
def test_jax_differentiates_through_the_parameters(tmp_path):
    jax = pytest.importorskip("jax")
    module = module_of(GBM, "jax", tmp_path)
    m0 = module.initial_moments(x=1.5)
    t = DT * STEPS
    for mu, s in GBM_VALUES[:2]:
        grad = jax.grad(lambda p: module.propagate(m0, steps=STEPS, params={"mu": p[0], "s": p[1]})[-1, 1])(
            jax.numpy.array([mu, s]))
        second = 1.5 ** 2 * np.exp(2 * mu * t + s * s * t)       # d/dmu: 2t, d/ds: 2 s t
        np.testing.assert_allclose(np.asarray(grad), [2 * t * second, 2 * s * t * second], rtol=1e-10)


@pytest.mark.parametrize("language", ["c", "cpp"])
def test_gbm_has_the_closed_form_in_c_and_cpp(language, tmp_path, monkeypatch):
    import test_parameters_c as driver
    monkeypatch.setattr(driver, "STEPS", STEPS)
    # the C++ driver's dual number, with the `value` the run-time exponential's substep count reads
    monkeypatch.setattr(driver, "CXX_DRIVER", driver.CXX_DRIVER.replace(
        "}}  // namespace ad", "inline double value(Dual a) {{ return a.v; }}\n}}  // namespace ad"))
    binary = driver._compile(tmp_path, system_of(GBM, RAW), language)
    m0 = gbm_exact(0.0, 0.0)[0]
    for mu, s in GBM_VALUES:
        rows = driver._run(binary, [mu, s], m0, None)
        assert rows["code"][0] == ["0"]
        exact = gbm_exact(mu, s)
        np.testing.assert_allclose(driver._floats(rows, "propagate"), exact, rtol=1e-12, atol=0)
        np.testing.assert_allclose(driver._floats(rows, "batch")[0], exact[1], rtol=1e-12, atol=0)
        if language == "c":
            np.testing.assert_allclose(driver._floats(rows, "step"), exact[1:], rtol=1e-12, atol=0)
        else:   # d/dmu (the driver seeds parameter 0) of the dual run: k t E[x^k]
            t = DT * np.arange(STEPS + 1)[:, None]
            np.testing.assert_allclose(driver._floats(rows, "dpropagate"), np.array([1, 2, 3]) * t * exact,
                                       rtol=1e-10, atol=1e-300)
    # a parameter that would need more than 2^20 substeps, and one that is not finite: prepare names mu
    for values in ([1e8, 0.1], [float("nan"), 0.1]):
        assert driver._run(binary, values, m0, None)["code"][0] == ["1"]


def test_central_coordinates_are_refused_when_asked_and_raw_is_the_default():
    with pytest.raises(TreeringcError) as info:
        system_of(GBM, CENTRAL)
    assert info.value.format().startswith("test.yaml:3:7: error: central coordinates are not available with "
                                          "`discretise: exact` when parameters multiply moments")
    from treeringc import build_system, load_spec_text
    system = build_system(load_spec_text(GBM.encode(), "test.yaml"), Options())   # central where available
    assert not system.central and "compiled in raw moments" in system.compile_notes[0]


@pytest.mark.parametrize("language", ["python", "jax"])
def test_an_ornstein_uhlenbeck_pair_with_parameter_rates_is_van_loan(language, tmp_path):
    module = module_of(OU, language, tmp_path)
    m0 = module.initial_moments()
    for k, c, s in [(1.2, 0.7, 0.3), (0.1, 3.0, 1.5), (-0.4, 0.2, 0.05), (30.0, 0.5, 2.0)]:
        trajectory = np.asarray(module.propagate(m0, steps=STEPS, params={"k": k, "c": c, "s": s}))
        reference = ou_reference(k, c, s)
        for name in ("x", "y", "x^2", "x*y", "y^2"):
            expected = np.array([row[name] for row in reference])
            np.testing.assert_allclose(trajectory[:, module.INDEX[name]], expected, rtol=1e-12,
                                       atol=1e-13 * np.max(np.abs(expected)), err_msg=f"{name} at {k, c, s}")


@pytest.mark.parametrize("options", [RAW, CENTRAL], ids=["raw", "central"])
def test_a_parameter_only_in_the_noise_keeps_the_compile_time_exponential(options, tmp_path):
    """s only in b: A is constant, its exponential taken at compile time; the forcing is a prepared coefficient."""
    text = OU.replace("-k*x", "-1.2*x").replace("x - c*y", "x - 0.7*y").replace("  k: 1.2\n  c: 0.7\n", "")
    system = system_of(text, options)
    assert system.exponential is None and system.central == (options is CENTRAL)
    module = import_generated(system, tmp_path)
    m0 = module.initial_moments()
    for s in (0.3, 2.0, 0.0):
        trajectory = module.propagate(m0, steps=STEPS, params={"s": s})
        names = list(module.MOMENTS)
        if module.COORDINATES == "central":
            trajectory, names = module.to_raw(trajectory), list(module.RAW_MOMENTS)
        reference = ou_reference(1.2, 0.7, s)
        for name in ("x", "y", "x^2", "x*y", "y^2"):
            expected = np.array([row[name] for row in reference])
            np.testing.assert_allclose(trajectory[:, names.index(name)], expected, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("language", ["python", "jax"])
def test_equal_to_the_spec_with_the_numbers_written_in(language, tmp_path):
    """The run-time exponential at p equals the compile-time exponential of the spec with p as constants."""
    module = module_of(GBM, language, tmp_path)
    for number, (mu, s) in enumerate(GBM_VALUES):
        (tmp_path / str(number)).mkdir()
        folded = import_generated(system_of(substituted(GBM, {"mu": mu, "s": s}), RAW), tmp_path / str(number),
                                  language)
        assert folded.__doc__ is not None and "compile time" in folded.__doc__
        m0 = folded.initial_moments()
        np.testing.assert_allclose(np.asarray(module.propagate(m0, steps=STEPS, params={"mu": mu, "s": s})),
                                   folded.propagate(m0, steps=STEPS), rtol=1e-12, atol=0)


def probed_generator(module, prepared):
    """A(p) and b(p) of the generated step's own A m and b (numpy module, no inputs)."""
    n = len(module.MOMENTS)
    atoms = module._atoms_one((), prepared)
    a = np.array([module._linear(list(np.eye(n)[j]), atoms) for j in range(n)]).T
    return a, np.array(module._forcing(atoms), dtype=float)


def test_the_error_bound_holds_and_the_step_is_the_exponential(tmp_path):
    """||A(p)||_inf <= the generated bound; the step is expm(dt [[A, b], [0, 0]]) [m; 1] at parameter values
    from one substep to hundreds; a parameter past 2^20 substeps is refused at preparation, naming it."""
    module = module_of(OU, "python", tmp_path)
    m = np.array([0.3, -0.2, 0.5, 0.1, 0.4, 0.2])[:len(module.MOMENTS)]
    substeps = []
    for k, c, s in [(0.1, 0.2, 0.3), (1.2, 0.7, 0.3), (-5.0, 40.0, 3.0), (2000.0, -1.0, 0.5)]:
        params = {"k": k, "c": c, "s": s}
        prepared = module._prepare(params)
        a, b = probed_generator(module, prepared)
        bound = module._norm_bound((), prepared)
        assert np.max(np.sum(np.abs(a), axis=1)) <= bound * (1 + 1e-15)
        substeps.append(max(1, int(np.ceil(DT * bound))))
        augmented = np.zeros((len(m) + 1, len(m) + 1))
        augmented[:-1, :-1], augmented[:-1, -1] = a, b
        reference = (scipy_linalg.expm(augmented * DT) @ np.append(m, 1.0))[:-1]
        np.testing.assert_allclose(module.step(m, params=params), reference, rtol=1e-12,
                                   atol=1e-13 * np.max(np.abs(reference)))
    assert min(substeps) == 1 and max(substeps) > 100, substeps
    with pytest.raises(ValueError, match="parameter 'k': the exact step would need more than 1048576"):
        module.step(m, params={"k": 1e8, "c": 0.7, "s": 0.3})


def test_inputs_and_parameters_in_one_matrix(tmp_path):
    """dx = -(k + u) x dt + sigma dW: the bound reads |u| and |k|; E[x] and Var against the closed form."""
    text = ("treeringc: 1\nname: rate\ntime: {continuous: true, dt: 0.3, discretise: exact}\nwiener: [W]\n"
            "inputs: [u]\nparameters: {k: 0.5, sigma: 0.5}\nstates:\n  x: {drift: -(k + u)*x, diffusion: {W: sigma}}\n"
            "moments: [x, x^2]\n")
    module = module_of(text, "python", tmp_path)
    mean, var = 2.0, 0.3
    for k, u, sigma in [(0.5, 0.1, 0.5), (3.0, -2.0, 1.0), (-1.0, 40.0, 0.2)]:
        rate = k + u
        decay = np.exp(-rate * 0.3)
        new_var = decay ** 2 * var + sigma ** 2 * (1 - decay ** 2) / (2 * rate)
        out = module.step(np.array([mean, var + mean ** 2]), np.array([u]), params={"k": k, "sigma": sigma})
        np.testing.assert_allclose(out, [decay * mean, new_var + (decay * mean) ** 2], rtol=1e-13)
        assert module._norm_bound([u], module._prepare({"k": k, "sigma": sigma})) >= 2 * abs(rate)


@pytest.mark.parametrize("language", ["python", "jax"])
def test_bad_parameters_raise_a_value_error_naming_them(language, tmp_path):
    module = module_of(GBM, language, tmp_path)
    m0 = module.initial_moments(x=1.0)
    for params, message in [({"mu": 1e8, "s": 0.1}, "parameter 'mu': the exact step would need more than"),
                            ({"mu": float("nan"), "s": 0.1}, "parameter 'mu' must be finite"),
                            ({"mu": 0.1, "s": 1e200}, "is not finite")]:
        with pytest.raises(ValueError, match=message):
            module.step(m0, params=params)
        with pytest.raises(ValueError, match=message):
            module.propagate(m0, steps=3, params=params)


def test_the_basis_report_shows_the_matrix_reads_the_parameters():
    from treeringc.tools.basis_report import as_dict, as_text
    system = system_of(GBM, RAW)
    text = as_text(system)
    assert "moment ODE (Ito), its matrix A reading the parameters mu, s:" in text
    assert "d/dt E[x^2] = (s^2 + 2*mu)*E[x^2]" in text
    report = as_dict(system)
    assert report["matrix_parameters"] == ["mu", "s"]
    assert [row["rhs"] for row in report["rhs"]][0] == "mu*E[x]"
    assert system_of(OU, RAW).exponential is not None
    assert as_dict(system_of(OU, RAW))["matrix_parameters"] == ["k", "c"]


def test_verify_takes_parameters_of_an_exact_sde(tmp_path):
    """`treeringc verify --param`: the module steps at the values, the SDE's simulation sees them in its drift
    and diffusion; a wrong value on either side fails."""
    from treeringc.frontend.spec import load_spec_text
    from treeringc.tools import verify
    from treeringc.tools.simulate import Scenario
    spec = load_spec_text(GBM.encode(), "gbm.yaml")
    system = system_of(GBM, RAW)
    scenario = Scenario(8, np.zeros((8, 0)), (), (("mu", -0.5), ("s", 0.3)))
    assert verify.run(spec, system, scenario, 20000, 3).passed
    module = verify.load_module(verify.generated_source(system), system.name)
    propagate = module.propagate
    module.propagate = lambda m0, steps, inputs, params: propagate(m0, steps, inputs, params=dict(params, mu=-0.3))
    assert not verify.run(spec, system, scenario, 20000, 3, module=module).passed


# dx = -k x dt + u dW: A reads the parameter k alone, b = (0, u^2) reads the input. E[x] decays by e^(-k dt),
# E[x^2] <- e^(-2 k dt) E[x^2] + u^2 (1 - e^(-2 k dt)) / (2 k)
INPUT_NOISE = """treeringc: 1
name: noisy
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W]
inputs: [u]
parameters: {k: 0.8}
states:
  x: {drift: -k*x, diffusion: {W: u}}
initial:
  x: 1.0
moments: [x, x^2]
"""
RATE = ("treeringc: 1\nname: rate\ntime: {continuous: true, dt: 0.3, discretise: exact}\nwiener: [W]\n"
        "inputs: [u]\nparameters: {k: 0.5, sigma: 0.5}\nstates:\n  x: {drift: -(k + u)*x, diffusion: {W: sigma}}\n"
        "moments: [x, x^2]\n")


def input_noise_exact(k, u, steps=STEPS):
    """Closed-form E[x], E[x^2] of INPUT_NOISE from x = 1, inputs u (one per step)."""
    rows, mean, second = [[1.0, 1.0]], 1.0, 1.0
    for value in np.broadcast_to(u, (steps,)):
        decay = np.exp(-2 * k * DT)
        mean, second = mean * np.exp(-k * DT), decay * second + value ** 2 * -np.expm1(-2 * k * DT) / (2 * k)
        rows.append([mean, second])
    return np.array(rows)


def test_a_matrix_of_parameters_alone_is_prepared_once_per_call():
    """The IR's stage: A of parameters alone is "prepare" (its exponential once per call), A reading an input
    "step"; b is "prepare" when it reads no input either."""
    stages = {name: (system.exponential.stage, system.exponential.forcing_stage)
              for name, system in [("gbm", system_of(GBM, RAW)), ("ou", system_of(OU, RAW)),
                                   ("noise", system_of(INPUT_NOISE, RAW)), ("rate", system_of(RATE, RAW))]}
    assert stages == {"gbm": ("prepare", "prepare"), "ou": ("prepare", "prepare"), "noise": ("prepare", "step"),
                      "rate": ("step", "prepare")}
    assert system_of(OU, RAW).exponential.forcing_rows == (2, 4)      # x^2 (0.25) and y^2 (s^2)
    # x reads x; y reads x, y; x^2 reads x^2; x*y reads x^2, x*y; y^2 reads x*y, y^2 (and so x^2)
    assert system_of(OU, RAW).exponential.flow_pattern == ((0,), (0, 1), (2,), (2, 3), (2, 3, 4))
    assert system_of(GBM, RAW).exponential.flow_pattern == ((0,), (1,), (2,))


def test_the_flow_is_an_exact_zero_off_its_pattern(tmp_path):
    """The entries of the prepared flow and gain that the step skips (off RuntimeExponential.flow_pattern) are
    exact zeros, so skipping them changes no bit of a finite step."""
    module = module_of(OU, "python", tmp_path)
    pattern = system_of(OU, RAW).exponential.flow_pattern
    for k, c, s in [(1.2, 0.7, 0.3), (2000.0, -1.0, 0.5)]:
        phi, gain = module._prepared_flow(module._prepare({"k": k, "c": c, "s": s}))
        for i, row in enumerate(pattern):
            assert all(phi[i, j] == 0.0 for j in range(len(pattern)) if j not in row)
            assert all(phi[i, j] != 0.0 for j in row)
        assert gain[0, 0] == gain[1, 0] == 0.0 and np.all(gain[2:, 0] != 0.0)    # x, y: no forcing reaches them


def taylor_substeps(module, m, prepared, steps):
    """The per-step run-time exponential of the Taylor substeps on the moment vector (the step before the flow
    was prepared): s substeps of h = dt / s, each x + sum_k (h L)^k / k! [x; 1], with A and b probed."""
    a, b = probed_generator(module, prepared)
    substeps = max(1, int(np.ceil(DT * module._norm_bound((), prepared))))
    h, rows = DT / substeps, [m]
    for _ in range(steps):
        x = rows[-1]
        for _ in range(substeps):
            w = h * (a @ x + b)
            y = x + w
            for k in range(2, 19):
                w = h / k * (a @ w)
                y = y + w
            x = y
        rows.append(x)
    return np.array(rows)


@pytest.mark.parametrize("language", ["python", "jax"])
def test_the_prepared_flow_is_the_per_step_exponential_and_is_taken_once(language, tmp_path, monkeypatch):
    """The prepared flow Phi m + G c equals the Taylor substeps applied at every step, and `propagate` prepares
    it once per call, whatever the number of steps. Both round about s units in the last place per step (the
    substeps one after another, or the squarings of their matrix), so they agree to about 1e-14 at one
    substep and to s * 2e-14 at s of them (601 here at k = 2000)."""
    module = module_of(OU, language, tmp_path)
    if language == "jax":
        (tmp_path / "reference").mkdir()
    reference = module_of(OU, "python", tmp_path / "reference") if language == "jax" else module
    m0 = np.asarray(module.initial_moments())
    for k, c, s in [(1.2, 0.7, 0.3), (-0.4, 0.2, 0.05), (30.0, 0.5, 2.0), (2000.0, -1.0, 0.5)]:
        params = {"k": k, "c": c, "s": s}
        prepared = reference._prepare(params)
        expected = taylor_substeps(reference, m0, prepared, STEPS)
        tolerance = 2e-14 * max(1.0, np.ceil(DT * reference._norm_bound((), prepared)))
        np.testing.assert_allclose(np.asarray(module.propagate(m0, steps=STEPS, params=params)), expected,
                                   rtol=tolerance, atol=tolerance * np.max(np.abs(expected)), err_msg=str(params))
    if language == "python":
        calls = []
        prepared_flow = module._prepared_flow
        monkeypatch.setattr(module, "_prepared_flow", lambda p: calls.append(1) or prepared_flow(p))
        module.propagate(m0, steps=STEPS, params={"k": 1.2, "c": 0.7, "s": 0.3})
        module.propagate(np.stack([m0, m0]), steps=STEPS, params={"k": np.array([1.2, 3.0]), "c": 0.7, "s": 0.3})
        assert len(calls) == 2


def test_lone_steps_take_the_flow_once_per_parameter_values(tmp_path, monkeypatch):
    """numpy's `step` keeps the flow of the last parameters: steps under the same values are `propagate`'s
    rows and take the exponential once; other values (a scalar changed, a batch of them) get their own flow."""
    module = module_of(OU, "python", tmp_path)
    m0 = np.asarray(module.initial_moments())
    calls = []
    prepared_flow = module._prepared_flow
    monkeypatch.setattr(module, "_prepared_flow", lambda p: calls.append(1) or prepared_flow(p))
    for params in ({"k": 1.2, "c": 0.7, "s": 0.3}, {"k": 1.2, "c": 0.7, "s": 0.31},
                   {"k": np.array([1.2, 30.0]), "c": 0.7, "s": 0.3}):
        expected = np.asarray(module.propagate(np.broadcast_to(m0, np.shape(params["k"]) + m0.shape), steps=5,
                                               params=params))
        calls.clear()
        m = m0
        for t in range(5):
            m = module.step(m, params=params)
            np.testing.assert_array_equal(m, expected[t + 1], err_msg=f"{params} t={t}")
        assert len(calls) == 1, params


@pytest.mark.parametrize("language", ["python", "jax"])
def test_a_prepared_matrix_with_an_input_in_the_forcing(language, tmp_path):
    """A of the parameter alone, b of the input: the gain G times b(u) at every step, against the closed form,
    one trajectory and batched (inputs with a batch axis, parameters with another)."""
    module = module_of(INPUT_NOISE, language, tmp_path)
    m0 = np.asarray(module.initial_moments())
    u = 0.5 + 0.3 * np.sin(np.arange(STEPS))
    for k in (0.8, -0.3, 400.0):
        trajectory = np.asarray(module.propagate(m0, inputs=u[:, None], params={"k": k}))
        np.testing.assert_allclose(trajectory, input_noise_exact(k, u), rtol=1e-12, atol=1e-300)
    ks, inputs = np.array([0.8, 5.0]), np.stack([u, 2 * u], axis=1)[:, :, None]     # (steps, 2, 1)
    batch = np.asarray(module.propagate(m0, inputs=inputs, params={"k": ks}))
    for j in range(2):
        np.testing.assert_allclose(batch[:, j], input_noise_exact(ks[j], inputs[:, j, 0]), rtol=1e-12, atol=0)
    np.testing.assert_allclose(np.asarray(module.step(m0, np.array([0.7]), params={"k": 0.8})),
                               input_noise_exact(0.8, [0.7], steps=1)[1], rtol=1e-13)


@pytest.mark.parametrize("language", ["c", "cpp"])
def test_c_and_cpp_prepare_the_flow_and_take_the_input_per_step(language, tmp_path, monkeypatch):
    """INPUT_NOISE in C and C++: the flow prepared in the coefficient struct, b(u) per step, against the
    closed form; a parameter that would need more than 2^20 substeps is still refused by prepare."""
    import test_parameters_c as driver
    monkeypatch.setattr(driver, "STEPS", STEPS)
    monkeypatch.setattr(driver, "CXX_DRIVER", driver.CXX_DRIVER.replace(
        "}}  // namespace ad", "inline double value(Dual a) {{ return a.v; }}\n}}  // namespace ad"))
    binary = driver._compile(tmp_path, system_of(INPUT_NOISE, RAW), language)
    u = 0.5 + 0.3 * np.sin(np.arange(STEPS))
    for k in (0.8, -0.3, 400.0):
        rows = driver._run(binary, [k], [1.0, 1.0], u[:, None])
        assert rows["code"][0] == ["0"]
        np.testing.assert_allclose(driver._floats(rows, "propagate"), input_noise_exact(k, u), rtol=1e-12,
                                   atol=1e-300)
    assert driver._run(binary, [1e8], [1.0, 1.0], u[:, None])["code"][0] == ["1"]


@pytest.mark.slow   # JAX traces and compiles the gradient through the prepared flow
def test_jax_gradients_through_the_prepared_flow_match_finite_differences(tmp_path):
    jax = pytest.importorskip("jax")
    module = module_of(OU, "jax", tmp_path)
    m0 = module.initial_moments()

    def last(p):
        return module.propagate(m0, steps=20, params={"k": p[0], "c": p[1], "s": p[2]})[-1, module.INDEX["y^2"]]

    for point in ([1.2, 0.7, 0.3], [30.0, 0.5, 2.0]):
        point = np.array(point)
        grad = np.asarray(jax.grad(last)(jax.numpy.array(point)))
        step = 1e-6 * np.maximum(1.0, np.abs(point))
        differences = [(float(last(point + e)) - float(last(point - e))) / (2 * e[i])
                       for i, e in enumerate(np.diag(step))]
        np.testing.assert_allclose(grad, differences, rtol=1e-6, atol=1e-10)


@pytest.mark.parametrize("language", ["python", "jax"])
def test_the_table_step_style_gives_way_to_the_prepared_flow(language):
    """`--step-style table`: the prepared flow's A m and b stay straight-line (its substep matrix is built on
    the columns of the identity, which the tables' evaluation does not take), so the module is the default
    one but for its stamp (the options' digest)."""
    from treeringc import render
    bodies = []
    for style in ("auto", "table"):
        options = Options(central=False, step_style=style)
        (generated,) = render(system_of(INPUT_NOISE, options), language, options=options)
        assert "def _prepared_flow" in generated.content
        bodies.append([line for line in generated.content.splitlines() if not line.startswith("Generated by")])
    assert bodies[0] == bodies[1]


def test_casadi_still_refuses_a_prepared_flow_at_discretise():
    """The prepared flow is no fixed symbolic expression either (its substep count reads the parameters):
    `--lang casadi` keeps its refusal, located at `discretise: exact`."""
    from treeringc import render
    system = system_of(GBM, RAW)
    assert system.exponential.stage == "prepare"
    with pytest.raises(TreeringcError) as info:
        render(system, "casadi")
    assert info.value.format().startswith("test.yaml:3:47: error: --lang casadi cannot express this spec's step")
