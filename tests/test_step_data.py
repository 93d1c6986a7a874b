"""The Python family's functions as data (backends/shared/python_table.py, `--step-style table`) against the
straight-line modules of the same system (`--step-style straight`), which test_generated_python.py,
test_jax_*.py, test_sde*.py and test_runtime_coefficients.py check against Monte Carlo, quadrature and
substituted constants: 100 steps, one trajectory and a batch, raw and central, with inputs, run-time
parameters (one set per trajectory), run-time coefficients, constraints, normal starts and the run-time
exponential; the conversions to and from raw moments. Agreement to 1e-14 relative to each moment's scale
over the trajectory (the two forms sum the same terms in another order). The JAX table step's jit(grad) is
checked against central finite differences of the numpy module, and vmap against the batched call."""
from __future__ import annotations

import functools
import importlib.util
import itertools
import re

import numpy as np
import pytest
import sympy
from sympy.codegen.cfunctions import expm1, log1p

from conftest import ROOT, system_of
from parametric_specs import SPECS as PARAMETRIC
from test_sde_runtime_expm import UNICYCLE as SDE_UNICYCLE
from treeringc import render
from treeringc.backends.jax.printer import JaxProgramPrinter
from treeringc.backends.shared import python_program, python_table
from treeringc.ir.runtime import runtime_program
from treeringc.options import Budget, Options

TOL = 1e-14
STEPS = 100
BATCH = 4
_names = itertools.count()
CAR = PARAMETRIC["car"] + ("outputs: {mean: [x, y], covariance: [x, y]}\n"
                           "constraints:\n  wall: {violated_if: \"y - wall - v_max > 0\", args: [wall]}\n")
SPECS = {
    "dubins": (ROOT / "specs" / "dubins.yaml").read_text(),
    "unicycle_inputs": (ROOT / "specs" / "unicycle_inputs.yaml").read_text(),
    "dubins_gaussian": (ROOT / "specs" / "dubins_gaussian.yaml").read_text(),
    "car_params_constraint": CAR,
    "runtime_coefficients": (ROOT / "tests" / "data" / "runtime_coefficients" / "bike_rtc_params.yaml").read_text(),
    "sde_exponential": SDE_UNICYCLE,
    "sde_rhs": (ROOT / "specs" / "car_sde.yaml").read_text(),
}


def generated(system, directory, language, style):
    """The module of `system` in `language`, its functions printed in `style` (--step-style)."""
    options = Options(central=system.central, step_style=style)
    (file,) = render(system, language, options=options)
    path = directory / f"{style}_{file.name}"
    path.write_text(file.content)
    spec = importlib.util.spec_from_file_location(f"step_data_{next(_names)}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, file.content


def assert_agree(got, want, what, scale=None):
    """got == want to TOL relative to each column's largest |want| (or to `scale`: from_raw subtracts raw
    moments, so its rounding is that of the raw moments it reads, not of its small results)."""
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape, what
    if scale is None:
        scale = np.abs(want).reshape(-1, want.shape[-1]).max(axis=0)
    error = np.max(np.abs(got - want) / np.where(scale > 0, scale, 1.0))
    assert error <= TOL, f"{what}: {error:.3g} relative"


def problem(module, rng, batch):
    """A start (point values for lawless states, spread per trajectory), inputs and parameters."""
    shape = () if batch is None else (batch,)
    params = {}
    if getattr(module, "PARAMETERS", ()):
        params = {"params": {k: v * rng.uniform(0.9, 1.1, shape) for k, v in module.DEFAULT_PARAMETERS.items()}}
    point = {}
    for name in module.DECLARED_STATES:
        try:
            m0 = module.initial_moments(**point, **params)
            break
        except ValueError as error:
            if f"{name!r}" not in str(error):
                raise
            point[name] = rng.uniform(-0.5, 0.5, shape)
    else:
        m0 = module.initial_moments(**point, **params)
    m0 = np.asarray(m0)
    if batch is not None and m0.ndim == 1:
        m0 = np.broadcast_to(m0, (batch,) + m0.shape)
    inputs = {}
    if module.INPUTS:
        # positive: the run-time coefficients' spec reads sqrt(v)
        inputs = {"inputs": rng.uniform(0.2, 1.0, (STEPS,) + shape + (len(module.INPUTS),))}
    else:
        inputs = {"steps": STEPS}
    return m0, inputs, params


# (spec, central) pairs: the run-time exponential exists in raw coordinates only (the compiler refuses central)
CASES = [(name, central) for name in sorted(SPECS) for central in (False, True)
         if not (central and name == "sde_exponential")]
CASE_IDS = [f"{name}-{'central' if central else 'raw'}" for name, central in CASES]


@pytest.mark.parametrize("name, central", CASES, ids=CASE_IDS)
def test_numpy_table_equals_straight_line(name, central, tmp_path):
    system = system_of(SPECS[name], Options(central=central))
    table, text = generated(system, tmp_path, "python", "table")
    straight, straight_text = generated(system, tmp_path, "python", "straight")
    assert "_Table(" in text and "_Table(" not in straight_text
    rng = np.random.default_rng(3)
    for batch in (None, BATCH):
        m0, inputs, params = problem(straight, rng, batch)
        want = straight.propagate(m0, **inputs, **params)
        assert_agree(table.propagate(m0, **inputs, **params), want, f"{name} propagate, batch {batch}")
        u = () if not straight.INPUTS else (inputs["inputs"][0],)
        assert_agree(table.step(want[5], *u, **params), straight.step(want[5], *u, **params), f"{name} step")
        if system.central:
            raw = straight.to_raw(want)
            assert_agree(table.to_raw(want), raw, f"{name} to_raw")
            assert_agree(table.from_raw(raw), straight.from_raw(raw), f"{name} from_raw", np.abs(raw).max())
        if system.rhs is not None:
            assert_agree(table.rhs(want[3], *u), straight.rhs(want[3], *u), f"{name} rhs")
    if "constraint" in name:
        m = want[-1]
        assert_agree(np.stack(table.constraint_moments(m, "wall", wall=1.5, **params)),
                     np.stack(straight.constraint_moments(m, "wall", wall=1.5, **params)), "constraint")
    if "gaussian" in name:
        mean, cov = np.array([0.1, -0.2, 0.05]), np.diag([0.04, 0.02, 0.01])
        start = straight.initial_moments_gaussian(mean, cov, states=("x", "y", "theta"))
        assert_agree(table.propagate(start, steps=STEPS), straight.propagate(start, steps=STEPS), "normal start")


# XLA's compiles of the run-time exponential (a Taylor loop and a matrix power behind lax.cond) and of the
# parametric car's several batch shapes take a minute or more on a loaded 2-core machine: those cases run with
# the slow tests
JAX_SLOW = {"sde_exponential", "car_params_constraint"}
JAX_CASES = [pytest.param(name, central, marks=[pytest.mark.slow] if name in JAX_SLOW else [])
             for name, central in CASES]


@pytest.mark.parametrize("name, central", JAX_CASES, ids=CASE_IDS)
def test_jax_table_equals_straight_line(name, central, tmp_path):
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    system = system_of(SPECS[name], Options(central=central))
    table, _ = generated(system, tmp_path, "jax", "table")
    straight, _ = generated(system, tmp_path, "python", "straight")
    rng = np.random.default_rng(4)
    for batch in (None, BATCH):
        m0, inputs, params = problem(straight, rng, batch)
        want = straight.propagate(m0, **inputs, **params)
        assert_agree(table.propagate(m0, **inputs, **params), want, f"{name} propagate, batch {batch}")
        if system.central:
            raw = straight.to_raw(want)
            assert_agree(table.to_raw(want), raw, f"{name} to_raw")
            assert_agree(table.from_raw(raw), straight.from_raw(raw), f"{name} from_raw", np.abs(raw).max())
        if system.rhs is not None:
            u = () if not straight.INPUTS else (inputs["inputs"][0],)
            assert_agree(table.rhs(want[3], *u), straight.rhs(want[3], *u), f"{name} rhs")
    # vmap over trajectories gives the batched call's result (one trace for the whole batch)
    if not params and straight.INPUTS:
        m0, inputs, _ = problem(straight, rng, BATCH)
        mapped = jax.vmap(lambda m, u: table.propagate(m, inputs=u), in_axes=(0, 1), out_axes=1)
        assert_agree(mapped(m0, inputs["inputs"]), straight.propagate(m0, **inputs), f"{name} vmap")


@pytest.mark.parametrize("name, central", [("unicycle_inputs", False), ("unicycle_inputs", True),
                                           ("runtime_coefficients", True),
                                           pytest.param("sde_exponential", False, marks=pytest.mark.slow)])
def test_jax_table_gradient_matches_finite_differences(name, central, tmp_path):
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    system = system_of(SPECS[name], Options(central=central))
    table, _ = generated(system, tmp_path, "jax", "table")
    straight, _ = generated(system, tmp_path, "python", "straight")
    rng = np.random.default_rng(5)
    m0, inputs, _ = problem(straight, rng, None)
    u = inputs["inputs"][:20]
    column = straight.INDEX["x^2"] if "x^2" in straight.INDEX else straight.INDEX["C[x^2]"]

    def loss(module, v):
        return module.propagate(m0, inputs=v)[-1, column]

    gradient = np.asarray(jax.jit(jax.grad(lambda v: loss(table, v)))(u))
    h = 1e-5
    for t, i in [(0, 0), (7, 1), (19, 0)]:
        up, down = u.copy(), u.copy()
        up[t, i] += h
        down[t, i] -= h
        difference = (loss(straight, up) - loss(straight, down)) / (2 * h)
        assert abs(gradient[t, i] - difference) <= 1e-6 * max(1.0, abs(difference)), (t, i)


@pytest.mark.parametrize("name, central", [("unicycle_inputs", True),
                                           pytest.param("runtime_coefficients", True, marks=pytest.mark.slow)])
def test_jax_table_step_under_vmap_is_its_batch(name, central, tmp_path):
    """vmap takes its axis as one more batch axis of the module's own (jax/table_evaluation.jinja:
    _batched_natively): batched starts, inputs and parameters, unbatched starts, a batch of the module's own
    inside vmap, and the derivatives under vmap, against the numpy module's batch and its finite differences."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    system = system_of(SPECS[name], Options(central=central))
    table, text = generated(system, tmp_path, "jax", "table")
    straight, _ = generated(system, tmp_path, "python", "straight")
    assert "_batched_natively(_advance)" in text
    rng = np.random.default_rng(6)
    m0, inputs, params = problem(straight, rng, BATCH)
    u = inputs["inputs"][0]
    given = {} if not params else {"params": params["params"]}
    if params:   # one parameter set per trajectory, batched by vmap as the starts and inputs
        mapped = jax.vmap(lambda m, v, p: table.step(m, v, p))(m0, u, params["params"])
    else:
        mapped = jax.vmap(table.step)(m0, u)
    assert_agree(mapped, straight.step(m0, u, **given), f"{name} vmap step")
    one = {} if not params else {"params": {k: v[0] for k, v in params["params"].items()}}
    start = np.asarray(m0[0])
    assert_agree(jax.vmap(lambda v: table.step(start, v, **one))(u), straight.step(start, u, **one),
                 f"{name} vmap over the inputs alone")
    # a batch of the module's own (2 x BATCH starts) inside vmap over 2 input rows
    starts, rows = np.stack([m0, m0[::-1]]), u[:2]
    assert_agree(jax.vmap(lambda m, v: table.step(m, v, **one))(starts, rows),
                 straight.step(starts, rows[:, None, :], **one), f"{name} own batch inside vmap")
    column = straight.INDEX["C[x^2]"]
    v = inputs["inputs"][:10]

    def loss(module, start, w):
        return module.propagate(start, inputs=w, **one)[-1, column]

    gradients = np.asarray(jax.jit(jax.vmap(jax.grad(lambda m, w: loss(table, m, w), argnums=1),
                                            in_axes=(0, 1)))(m0, v))
    h = 1e-5
    for b, t, i in [(0, 0, 0), (2, 9, 1), (3, 4, 0)]:
        up, down = v[:, b].copy(), v[:, b].copy()
        up[t, i] += h
        down[t, i] -= h
        difference = (loss(straight, m0[b], up) - loss(straight, m0[b], down)) / (2 * h)
        assert abs(gradients[b, t, i] - difference) <= 1e-6 * max(1.0, abs(difference)), (b, t, i)
    # a planner's gradient: of a loss summed over vmap's trajectories, through propagate's scan (it failed:
    # the step's tangent under vmap came out with the batch axis last), equal to each trajectory's own
    summed = np.asarray(jax.jit(jax.grad(lambda m, w: jax.vmap(lambda a, b: loss(table, a, b), in_axes=(0, 1))(m, w)
                                         .sum(), argnums=1))(m0, v))
    np.testing.assert_allclose(summed, np.moveaxis(gradients, 0, 1), rtol=1e-12, atol=1e-12 * np.abs(gradients).max())
    forward = np.asarray(jax.vmap(jax.jacfwd(lambda w: table.step(start, w, **one)[column]))(u))
    for b in range(BATCH):
        for i in range(u.shape[-1]):
            up, down = u[b].copy(), u[b].copy()
            up[i] += h
            down[i] -= h
            difference = (straight.step(start, up, **one)[column] - straight.step(start, down, **one)[column]) / (2 * h)
            assert abs(forward[b, i] - difference) <= 1e-6 * max(1.0, abs(difference)), (b, i)


def test_the_choice_follows_the_threshold_and_the_option():
    system = system_of(SPECS["dubins"], Options(central=False))
    size = python_table.function_size(system.updates)
    assert python_table.chosen(system.updates, "auto", size - 1)
    assert not python_table.chosen(system.updates, "auto", size)
    assert python_table.chosen(system.updates, "table", 10 ** 9)
    assert not python_table.chosen(system.updates, "straight", 0)


def test_tables_are_reproducible_byte_for_byte():
    system = system_of(SPECS["runtime_coefficients"], Options(central=True))
    options = Options(central=True, step_style="table")
    first, second = render(system, "python", options=options), render(system, "python", options=options)
    assert first[0].content == second[0].content


@pytest.mark.parametrize("name, central", [("unicycle_inputs", False), ("runtime_coefficients", True),
                                           ("sde_exponential", False)])
def test_numpy_table_one_trajectory_equals_a_batch_bit_for_bit(name, central, tmp_path):
    """As the straight-line module's Python-float path does (test_python_fast_path.py): a batch adds each
    row's terms in the order one trajectory does."""
    system = system_of(SPECS[name], Options(central=central))
    table, _ = generated(system, tmp_path, "python", "table")
    m0, inputs, params = problem(table, np.random.default_rng(6), None)
    single = table.propagate(m0, **inputs, **params)
    batched_inputs = {"inputs": inputs["inputs"][:, None]} if "inputs" in inputs else inputs
    for batch in (1, 3):
        starts = np.broadcast_to(m0, (batch,) + m0.shape)
        if batch > 1 and "inputs" in inputs:
            batched_inputs = {"inputs": np.broadcast_to(inputs["inputs"][:, None], (STEPS, batch, len(table.INPUTS)))}
        batched = table.propagate(starts, **batched_inputs, **params)
        assert np.array_equal(batched[:, 0], single), f"batch of {batch}"


# The step's run-time coefficients as data (backends/shared/python_program.py): a register program whose
# outputs are checked against SymPy's evaluation of the same expressions at 30 digits (independent of both
# printers), with every function the data form evaluates: the program's own, divisions, roots, powers.
_PROGRAM_FUNCTIONS_SPEC = (
    lambda u, v, p: sympy.tan(u) * v / p + sympy.exp(-u ** 2 / 7) - expm1(v * p) ** 3,
    lambda u, v, p: sympy.sqrt(p + u ** 2) * sympy.sin(v) ** 2 - 3 * sympy.cos(u * v) / (1 + v ** 2),
    lambda u, v, p: sympy.atan(u - v) + log1p(v ** 2) * sympy.Abs(u - 0.75) + sympy.log(p) * sympy.sinc(u),
    lambda u, v, p: (u + v) ** 5 - u ** 5 - 5 * u ** 4 * v + sympy.Rational(1, 3) * p ** -2 + 0.1,
    lambda u, v, p: sympy.Integer(2),
)


def _program_module(program, tmp_path):
    """The JAX module text's program pieces (jax/program_data.jinja) for `program`, imported alone, and its
    ProgramTable."""
    from treeringc.backends.render import builtin_template_dir, environment
    table = python_program.program_table("_COEFFICIENTS", program, JaxProgramPrinter())
    env = environment((str(builtin_template_dir()),))
    text = ("import base64\nimport functools\nimport jax\nimport jax.numpy as jnp\nimport numpy as np\n\n\n"
            + env.get_template("shared/python_table.jinja").render(table_constants=[]) + "\n\n"
            + env.get_template("jax/program_data.jinja").render(program_table=table))
    path = tmp_path / f"program_{next(_names)}.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, table


def test_jax_program_as_data_equals_sympy(tmp_path):
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    u, v, p = sympy.symbols("u v p", real=True)
    program = runtime_program([("u0", u), ("u1", v), ("a3", p)],
                              [(f"b{k}", f(u, v, p)) for k, f in enumerate(_PROGRAM_FUNCTIONS_SPEC)])
    module, table = _program_module(program, tmp_path)
    assert len(table.levels) < len(program.assignments)
    rng = np.random.default_rng(7)
    points = np.stack([rng.uniform(-1, 1, 5), rng.uniform(-1, 1, 5), rng.uniform(0.5, 2, 5)])
    values = jax.jit(lambda x: module._program_values(module._COEFFICIENTS, (x[0], x[1], x[2]), (5,),
                                                      jax.numpy.float64))
    got = np.asarray(values(points))
    for k, (_, expr) in enumerate(zip(program.output_names, _PROGRAM_FUNCTIONS_SPEC)):
        for j in range(5):
            want = float(expr(u, v, p).evalf(30, subs={u: points[0, j], v: points[1, j], p: points[2, j]}))
            assert abs(got[k, j] - want) <= 1e-14 * max(1.0, abs(want)), (k, j, got[k, j], want)
    # reverse mode through the levels against central differences of SymPy's values
    first = jax.jit(jax.grad(lambda x: module._program_values(module._COEFFICIENTS, (x[0], x[1], x[2]), (),
                                                                jax.numpy.float64)[0]))(points[:, 0])
    assert_sympy_gradient(first, _PROGRAM_FUNCTIONS_SPEC[0](u, v, p), (u, v, p), points[:, 0])


def assert_sympy_gradient(gradient, expr, symbols, point):
    """`gradient` of `expr` at `point` (values of `symbols`) equals central differences of SymPy's values."""
    h = 1e-6
    for i, symbol in enumerate(symbols):
        up, down = dict(zip(symbols, point)), dict(zip(symbols, point))
        up[symbol] += h
        down[symbol] -= h
        difference = float((expr.evalf(30, subs=up) - expr.evalf(30, subs=down)) / (2 * h))
        assert abs(float(gradient[i]) - difference) <= 1e-7 * max(1.0, abs(difference)), i


def test_the_program_levels_split_into_passes_keep_the_bits(tmp_path, monkeypatch):
    """A level split into passes of the scan (python_program._passes: the split that pads least) gives the
    same values and gradient to the last bit as one pass per level, in fewer padded entries."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    u, v, p = sympy.symbols("u v p", real=True)
    deep = sympy.tan(sympy.exp(sympy.sin(u * v) + p) * v)
    program = runtime_program([("u0", u), ("u1", v), ("a3", p)],
                              [(f"b{k}", f(u, v, p)) for k, f in enumerate(_PROGRAM_FUNCTIONS_SPEC)]
                              # a wide last level: sums that read the end of a chain of functions
                              + [(f"c{k}", (k + u) * deep + k * v + p) for k in range(1, 13)])
    points = np.stack([np.linspace(-1, 1, 5), np.linspace(1, -0.5, 5), np.linspace(0.5, 2, 5)])
    values, gradients, shapes = [], [], []
    monkeypatch.setattr(python_program, "_PASS_ENTRIES", 0)   # passes cost nothing: split wherever it pads less
    for split in (1, 16):
        monkeypatch.setattr(python_program, "_SPLIT_AT_MOST", split)
        module, table = _program_module(program, tmp_path)
        shapes.append((table.n_levels, (table.width + 1) * sum(table.columns)))

        def outputs(x, batch, module=module):
            return module._program_values(module._COEFFICIENTS, (x[0], x[1], x[2]), batch, jax.numpy.float64)

        values.append(np.asarray(jax.jit(lambda x: outputs(x, (5,)))(points)))
        gradients.append(np.asarray(jax.jit(jax.grad(lambda x: outputs(x, ()).sum()))(points[:, 0])))
    (levels, width), (passes, pass_width) = shapes
    assert passes > levels and passes * pass_width < levels * width, shapes
    assert np.array_equal(values[1], values[0]) and np.array_equal(gradients[1], gradients[0])


def test_the_program_columns_and_partial_sums_against_sympy(tmp_path, monkeypatch):
    """The sums of a pass as columns of terms (python_program: the t-th term of each node that has more than
    t, no scatter) with nodes of several lengths, and a node of more than _TERMS_PER_NODE terms as a sum of
    partial sums: the values against SymPy at 30 digits, one point, a batch and under vmap, and the gradient
    against central differences."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    u, v, p = sympy.symbols("u v p", real=True)
    long = sum((k + 1) * u ** (k % 3) * v ** (k % 2) * sympy.sin(p * k) for k in range(7)) + sympy.exp(u) * p
    expressions = [long, u * v + p, sympy.tan(u * v) * (u - v) + u * p - 2 * v + 3, sympy.cos(long) * u]
    program = runtime_program([("u0", u), ("u1", v), ("a3", p)], [(f"b{k}", e) for k, e in enumerate(expressions)])
    monkeypatch.setattr(python_program, "_TERMS_PER_NODE", 3)
    module, table = _program_module(program, tmp_path)
    assert len(table.columns) == 3 and table.columns[0] > table.columns[1] >= table.columns[2] > 0, table.columns
    rng = np.random.default_rng(9)
    points = np.stack([rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(0.5, 2, 6)])

    def outputs(x, batch):
        return module._program_values(module._COEFFICIENTS, (x[0], x[1], x[2]), batch, jax.numpy.float64)

    got = np.asarray(jax.jit(lambda x: outputs(x, (6,)))(points))
    mapped = np.asarray(jax.jit(jax.vmap(lambda x: outputs(x, ()), in_axes=1, out_axes=1))(points))
    for k, expr in enumerate(expressions):
        for j in range(6):
            want = float(expr.evalf(30, subs={u: points[0, j], v: points[1, j], p: points[2, j]}))
            assert abs(got[k, j] - want) <= 1e-14 * max(1.0, abs(want)), (k, j, got[k, j], want)
            assert abs(mapped[k, j] - want) <= 1e-14 * max(1.0, abs(want)), (k, j, mapped[k, j], want)
    gradient = np.asarray(jax.jit(jax.grad(lambda x: outputs(x, ())[3]))(points[:, 0]))
    assert_sympy_gradient(gradient, expressions[3], (u, v, p), points[:, 0])


def test_the_unrolled_program_against_sympy_and_the_scan(tmp_path, monkeypatch):
    """The program's levels without the scan's padding (_unrolled_passes, what a batch of _UNROLLED_BATCH or
    more takes; forced at every batch by _UNROLLED_BATCH = 0): nodes of several lengths, partial sums, every
    function kind and passes of one level merged. Its values against SymPy at 30 digits (one point, a batch,
    under vmap), the scan's to the last bit, its register file smaller than the scan's, and jit(grad) of a
    loss summed over vmap against each point's gradient and central differences. A register put in the
    wrong place of the compacted file, a dropped term or function fails it."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    u, v, p = sympy.symbols("u v p", real=True)
    long = sum((k + 1) * u ** (k % 3) * v ** (k % 2) * sympy.sin(p * k) for k in range(7)) + sympy.exp(u) * p
    deep = sympy.tan(sympy.exp(sympy.sin(u * v) + p) * v)   # a wide last level: passes of one level
    expressions = [long, sympy.tan(u * v) * (u - v) + u * p - 2 * v + 3, sympy.cos(long) * u] + [
        f(u, v, p) for f in _PROGRAM_FUNCTIONS_SPEC] + [(k + u) * deep + k * v + p for k in range(1, 13)]
    program = runtime_program([("u0", u), ("u1", v), ("a3", p)], [(f"b{k}", e) for k, e in enumerate(expressions)])
    monkeypatch.setattr(python_program, "_TERMS_PER_NODE", 3)
    monkeypatch.setattr(python_program, "_PASS_ENTRIES", 0)   # levels split into passes: the unrolled form merges them
    monkeypatch.setattr(python_program, "_SPLIT_AT_MOST", 16)
    module, table = _program_module(program, tmp_path)
    rng = np.random.default_rng(10)
    points = np.stack([rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(0.5, 2, 6)])

    def outputs(x, batch):
        return module._program_values(module._COEFFICIENTS, (x[0], x[1], x[2]), batch, jax.numpy.float64)

    scanned = np.asarray(jax.jit(lambda x: outputs(x, (6,)))(points))   # below _UNROLLED_BATCH: the scan
    assert "scan" in str(jax.make_jaxpr(lambda x: outputs(x, (6,)))(points))
    module._UNROLLED_BATCH = 0   # before the next traces: every batch size takes the unrolled levels
    assert "scan" not in str(jax.make_jaxpr(lambda x: outputs(x, (6,)))(points))
    size, _, levels = module._unrolled_passes(module._COEFFICIENTS, 4)
    assert size < module._COEFFICIENTS.registers and len(levels) < table.n_levels, (size, len(levels))
    got = np.asarray(jax.jit(lambda x: outputs(x, (6,)))(points))
    mapped = np.asarray(jax.jit(jax.vmap(lambda x: outputs(x, ()), in_axes=1, out_axes=1))(points))
    one = np.asarray(jax.jit(lambda x: outputs(x, ()))(points[:, 2]))
    assert np.array_equal(got, scanned), np.max(np.abs(got - scanned))
    for k, expr in enumerate(expressions):
        for j in range(6):
            want = float(expr.evalf(30, subs={u: points[0, j], v: points[1, j], p: points[2, j]}))
            for value in (got[k, j], mapped[k, j]) + ((one[k],) if j == 2 else ()):
                assert abs(value - want) <= 1e-14 * max(1.0, abs(want)), (k, j, value, want)
    # a planner's gradient: a loss summed over vmap's points, each point's own, and central differences
    weights = np.linspace(1.0, 2.0, len(expressions))

    def loss(x):
        return (outputs(x, ()) * weights).sum()

    summed = np.asarray(jax.jit(jax.grad(lambda x: jax.vmap(loss, in_axes=1)(x).sum()))(points))
    for j in range(6):
        own = np.asarray(jax.jit(jax.grad(loss))(points[:, j]))
        np.testing.assert_allclose(summed[:, j], own, rtol=1e-13, atol=1e-13)
        if j < 2:
            assert_sympy_gradient(own, sum(w * e for w, e in zip(weights, expressions)), (u, v, p), points[:, j])


@pytest.mark.parametrize("central", [True, pytest.param(False, marks=pytest.mark.slow)])
def test_jax_unrolled_program_step_against_numpy_and_finite_differences(central, tmp_path):
    """A module whose run-time coefficients are data (tests/data/runtime_coefficients, table forced) with the
    unrolled program at every batch (_UNROLLED_BATCH = 0): 100 steps against the straight-line numpy module,
    one trajectory, a batch and under vmap, and jit(grad) of a loss summed over vmap against each trajectory's
    gradient and finite differences of the numpy module."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    system = system_of(SPECS["runtime_coefficients"], Options(central=central))
    table, text = generated(system, tmp_path, "jax", "table")
    assert "_Program(" in text
    straight, _ = generated(system, tmp_path, "python", "straight")
    rng = np.random.default_rng(12)
    # a derivative's primal evaluates the program as its tangent does (the scan: _scanned_program), so that
    # reverse mode's graph holds one form of it; the forward alone the unrolled levels (no scan)
    m0, inputs, params = problem(straight, rng, BATCH)
    one = {} if not params else {"params": {k: v[0] for k, v in params["params"].items()}}
    v = inputs["inputs"][:3]

    def graphs(module):
        mapped = jax.vmap(lambda m, w: module.propagate(m, inputs=w, **one)[-1, 0], in_axes=(0, 1))
        return [str(jax.make_jaxpr(f)(v)).count("dynamic_update_slice") for f in (
            lambda w: mapped(m0, w), jax.grad(lambda w: mapped(m0, w).sum()),
            jax.grad(lambda w: module.propagate(m0, inputs=w, **one)[-1, :, 0].sum()))]

    scanned = graphs(generated(system, tmp_path, "jax", "table")[0])   # BATCH < _UNROLLED_BATCH: the scan
    table._UNROLLED_BATCH = 0   # before the first trace: every batch size takes the unrolled program
    forward, *derivatives = graphs(table)
    assert forward > scanned[0] and derivatives == scanned[1:], (forward, derivatives, scanned)
    for batch in (None, BATCH):
        m0, inputs, params = problem(straight, rng, batch)
        assert_agree(table.propagate(m0, **inputs, **params), straight.propagate(m0, **inputs, **params),
                     f"unrolled propagate, batch {batch}")
    m0, inputs, params = problem(straight, rng, BATCH)
    one = {} if not params else {"params": {k: v[0] for k, v in params["params"].items()}}
    v = inputs["inputs"][:10]
    mapped = jax.vmap(lambda m, w: table.propagate(m, inputs=w, **one), in_axes=(0, 1), out_axes=1)(m0, v)
    assert_agree(mapped, straight.propagate(m0, inputs=v, **one), "unrolled propagate under vmap")
    column = straight.INDEX["C[x^2]" if central else "x^2"]

    def loss(module, start, w):
        return module.propagate(start, inputs=w, **one)[-1, column]

    summed = np.asarray(jax.jit(jax.grad(lambda m, w: jax.vmap(lambda a, b: loss(table, a, b), in_axes=(0, 1))(m, w)
                                         .sum(), argnums=1))(m0, v))
    h = 1e-5
    for b in range(BATCH):
        own = np.asarray(jax.jit(jax.grad(lambda w: loss(table, m0[b], w)))(v[:, b]))
        np.testing.assert_allclose(summed[:, b], own, rtol=1e-12, atol=1e-12 * np.abs(own).max())
        t, i = (b * 3) % 10, b % 2
        up, down = v[:, b].copy(), v[:, b].copy()
        up[t, i] += h
        down[t, i] -= h
        difference = (loss(straight, m0[b], up) - loss(straight, m0[b], down)) / (2 * h)
        assert abs(own[t, i] - difference) <= 1e-6 * max(1.0, abs(difference)), (b, t, i)


def test_the_program_choice_follows_the_threshold_and_the_option(tmp_path):
    system = system_of(SPECS["runtime_coefficients"], Options(central=True))
    program = system.step_coefficients
    size = python_program.program_size(program)
    assert python_program.chosen(program, "auto", size - 1)
    assert not python_program.chosen(program, "auto", size)
    assert python_program.chosen(program, "table", 10 ** 9)
    assert not python_program.chosen(program, "straight", 0)
    # forced: the JAX module computes its run-time coefficients as data; numpy keeps them as code
    (jax_file,) = render(system, "jax", options=Options(central=True, step_style="table"))
    (numpy_file,) = render(system, "python", options=Options(central=True, step_style="table"))
    assert "_Program(" in jax_file.content and "_program_values(_COEFFICIENTS" in jax_file.content
    assert "_Program(" not in numpy_file.content
    (small,) = render(system, "jax", options=Options(central=True))
    assert "_Program(" not in small.content   # 39 operations: below PROGRAM_ABOVE, straight-line code
    # a function of two arguments is not a node of the data form: that program stays code
    u, v = sympy.symbols("u v", real=True)
    two = runtime_program([("u0", u), ("u1", v)], [("b0", sympy.atan2(u, v) + u * v)])
    assert python_program.data_form(two, "table", 0, JaxProgramPrinter()) is None
    assert python_program.data_form(program, "table", 0, JaxProgramPrinter()) is not None


@pytest.mark.slow
def test_central_bicycle_program_as_data_against_numpy(tmp_path):
    """The one shipped spec whose run-time coefficients are data by default (specs/bicycle.yaml, central:
    1936 operations): 100 steps against the numpy module (its straight-line program on libm), and jit(grad)
    against central differences of the numpy module. The tolerance is 1e-13, not TOL: XLA's cos/tan/exp differ
    from libm's by an ulp at times, which the straight-line JAX module shows as well (2.7e-14 from numpy,
    measured; the data form is 1.8e-15 from the straight-line JAX module)."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    # a generous budget: the central completion takes 20 s on a quiet machine, more than the default 60 s loaded
    system = system_of((ROOT / "specs" / "bicycle.yaml").read_text(),
                       Options(central=True, budget=Budget(max_seconds=900.0)))
    module, text = generated(system, tmp_path, "jax", "auto")
    numpy_module, _ = generated(system, tmp_path, "python", "auto")
    assert "_Program(" in text and "_atom_rows((" in text
    rng = np.random.default_rng(8)
    m0 = np.asarray(numpy_module.initial_moments_gaussian(np.zeros(3), 0.01 * np.eye(3)))
    u = rng.uniform(-1.0, 1.0, (STEPS, 2))
    want = numpy_module.propagate(m0, inputs=u)
    got = jax.jit(lambda v: module.propagate(m0, inputs=v))(u)
    scale = np.abs(want).max(axis=0)
    error = np.max(np.abs(np.asarray(got) - want) / np.where(scale > 0, scale, 1.0))
    assert error <= 1e-13, error
    column = numpy_module.INDEX["C[x^2]"]
    gradient = np.asarray(jax.jit(jax.grad(lambda v: module.propagate(m0, inputs=v)[-1, column]))(u[:20]))
    h = 1e-5
    for t, i in [(0, 0), (9, 1), (19, 0)]:
        up, down = u[:20].copy(), u[:20].copy()
        up[t, i] += h
        down[t, i] -= h
        difference = (numpy_module.propagate(m0, inputs=up)[-1, column]
                      - numpy_module.propagate(m0, inputs=down)[-1, column]) / (2 * h)
        assert abs(gradient[t, i] - difference) <= 1e-6 * max(1.0, abs(difference)), (t, i)


@pytest.mark.parametrize("name, central", [("unicycle_inputs", False), ("unicycle_inputs", True),
                                           ("car_params_constraint", True)])
def test_jax_gathering_table_step_against_numpy_and_finite_differences(name, central, tmp_path):
    """The table step's gathering form (each row's terms gathered and summed in order, _row_sums: what
    tables past _DENSE_ENTRIES take, such as the central order-6 car's) forced on a small system by
    _DENSE_ENTRIES = 0: 100 steps against the numpy module, one trajectory and a batch, under vmap, and its
    jit(grad) over the 100 steps against finite differences of the numpy module."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    system = system_of(SPECS[name], Options(central=central))
    table, text = generated(system, tmp_path, "jax", "table")
    assert "return _row_sums(table, values, weights, batch, dtype)" in text
    table._DENSE_ENTRIES = 0   # before the first trace: every table takes the gathering form
    straight, _ = generated(system, tmp_path, "python", "straight")
    assert table._dense_form(table._STEP) is None
    rng = np.random.default_rng(7)
    m0, inputs, params = problem(straight, rng, BATCH)
    assert_agree(table.propagate(m0, **inputs, **params), straight.propagate(m0, **inputs, **params),
                 f"{name} gathering propagate, batch {BATCH}")
    u = inputs["inputs"][0]
    if params:
        mapped = jax.vmap(lambda m, v, p: table.step(m, v, p))(m0, u, params["params"])
    else:
        mapped = jax.vmap(table.step)(m0, u)
    assert_agree(mapped, straight.step(m0, u, **params), f"{name} gathering step under vmap")
    m0, inputs, params = problem(straight, rng, None)
    v = inputs["inputs"]
    column = straight.INDEX["x^2"] if "x^2" in straight.INDEX else straight.INDEX["C[x^2]"]

    def loss(module, w):
        return module.propagate(m0, inputs=w, **params)[-1, column]

    def loss_and_trajectory(w):
        trajectory = table.propagate(m0, inputs=w, **params)
        return trajectory[-1, column], trajectory

    # one compile for the single trajectory and its gradient (the forward pass of the same jitted program)
    gradient, trajectory = jax.jit(jax.grad(loss_and_trajectory, has_aux=True))(v)
    assert_agree(trajectory, straight.propagate(m0, inputs=v, **params), f"{name} gathering propagate, batch None")
    gradient = np.asarray(gradient)
    h = 1e-5
    for t, i in [(0, 0), (7, 1 % v.shape[-1]), (19, 0)]:
        up, down = v.copy(), v.copy()
        up[t, i] += h
        down[t, i] -= h
        difference = (loss(straight, up) - loss(straight, down)) / (2 * h)
        assert abs(gradient[t, i] - difference) <= 1e-6 * max(1.0, abs(difference)), (t, i)


@pytest.mark.parametrize("name, central", [("dubins", False), ("dubins", True), ("unicycle_inputs", False),
                                           ("unicycle_inputs", True)])
def test_jax_gathering_table_step_is_numpy_table_step_bit_for_bit(name, central, tmp_path):
    """The gathering form adds each row's terms left to right as the numpy module's table step does, with no
    multiply-add fused (_row_sums carries each pass's products so that XLA stores them): over 100 steps its
    result is the numpy table module's to the last bit, one trajectory and a batch, jitted and under vmap.
    These tables have rows of a few terms, which alone would take one pass (a loop XLA inlines, fusing
    the products into multiply-adds: why every group has at least three passes)."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    system = system_of(SPECS[name], Options(central=central))
    table, _ = generated(system, tmp_path, "jax", "table")
    table._DENSE_ENTRIES = 0   # before the first trace: every table takes the gathering form
    numpy_table, _ = generated(system, tmp_path, "python", "table")
    lengths = [length for _, length, _, count in table._STEP.blocks if count]
    assert min(lengths) <= table._TERMS_PER_PASS, lengths
    rng = np.random.default_rng(11)
    for batch in (None, BATCH):
        m0, inputs, params = problem(numpy_table, rng, batch)
        want = numpy_table.propagate(m0, **inputs, **params)
        got = np.asarray(jax.jit(lambda m, v: table.propagate(m, STEPS, v))(m0, inputs.get("inputs")))
        assert np.array_equal(got, want), f"{name} batch {batch}: {np.max(np.abs(got - want)):.3g}"
    m0, inputs, _ = problem(numpy_table, rng, BATCH)
    u = inputs.get("inputs")
    mapped = jax.vmap(table.step)(m0) if u is None else jax.vmap(table.step)(m0, u[0])
    assert np.array_equal(np.asarray(mapped), numpy_table.step(m0, None if u is None else u[0]))


@pytest.mark.parametrize("name, central", [("unicycle_inputs", False), ("unicycle_inputs", True),
                                           ("dubins", True)])
def test_jax_blocked_table_step_against_numpy_and_finite_differences(name, central, tmp_path):
    """The dense form's blocks (_blocked_form: runs of rows, each times the pairs it reads, what a batch of
    _BLOCKED_BATCH or more takes) forced at every batch and matrix size by _BLOCKED_BATCH = _BLOCKED_ENTRIES
    = 0 on a small system: the blocks cover every row once and every term, and 100 steps agree with the
    straight-line numpy module, one trajectory and a batch, under vmap, and its jit(grad) with finite
    differences of the numpy module. A block that reads the wrong pairs or a row put back in the wrong place
    fails it."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    system = system_of(SPECS[name], Options(central=central))
    table, _ = generated(system, tmp_path, "jax", "table")
    table._BLOCKED_BATCH = table._BLOCKED_ENTRIES = 0   # before the first trace: every batch size and matrix
    # takes the blocks
    straight, _ = generated(system, tmp_path, "python", "straight")
    blocks, position = table._blocked_form(table._STEP)
    matrix = table._dense_form(table._STEP)[2]
    assert len(blocks) > 1 and not np.array_equal(position, np.arange(len(position))), "the blocks are trivial"
    assert sorted(position) == list(range(matrix.shape[0]))
    assert sum(block.size for _, block in blocks) < matrix.size
    assert sum(np.count_nonzero(block) for _, block in blocks) == np.count_nonzero(matrix)
    rng = np.random.default_rng(5)
    m0, inputs, params = problem(straight, rng, BATCH)
    assert_agree(table.propagate(m0, **inputs), straight.propagate(m0, **inputs), f"{name} blocked, batch {BATCH}")
    u = inputs["inputs"][0] if "inputs" in inputs else None   # the paper's car: no inputs, a table without weights
    mapped = jax.vmap(table.step)(m0) if u is None else jax.vmap(table.step)(m0, u)
    assert_agree(mapped, straight.step(m0, u), f"{name} blocked step under vmap")
    m0, inputs, params = problem(straight, rng, None)
    column = straight.INDEX["x^2"] if "x^2" in straight.INDEX else straight.INDEX["C[x^2]"]
    # the derivative with respect to the inputs, or to the start where there are none
    has_inputs = "inputs" in inputs
    argument = inputs["inputs"] if has_inputs else m0

    def loss(module, w):
        return (module.propagate(m0, inputs=w) if has_inputs else module.propagate(w, STEPS))[-1, column]

    def loss_and_trajectory(w):
        trajectory = table.propagate(m0, inputs=w) if has_inputs else table.propagate(w, STEPS)
        return trajectory[-1, column], trajectory

    gradient, trajectory = jax.jit(jax.grad(loss_and_trajectory, has_aux=True))(argument)
    assert_agree(trajectory, straight.propagate(m0, **inputs), f"{name} blocked propagate, batch None")
    gradient = np.asarray(gradient)
    h = 1e-5
    for index in [(0, 0), (7, 1), (19, 0)] if has_inputs else [(0,), (3,), (column,)]:
        up, down = argument.copy(), argument.copy()
        up[index] += h
        down[index] -= h
        difference = (loss(straight, up) - loss(straight, down)) / (2 * h)
        assert abs(gradient[index] - difference) <= 1e-6 * max(1.0, abs(difference)), index


def test_jax_dense_table_takes_the_blocks_from_the_batch_threshold(tmp_path):
    """A batch of _BLOCKED_BATCH trajectories or more multiplies the blocks (one dot each) of a matrix of at
    least _BLOCKED_ENTRIES entries, a smaller batch or matrix the one matrix (one dot): the choice is the
    static batch size's and the table's, and both give the same sums to rounding."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    table, _ = generated(system_of(SPECS["unicycle_inputs"], Options(central=True)), tmp_path, "jax", "table")
    step = table._STEP
    assert table._blocked_form(step) is None   # a small matrix: the one product at any batch size
    table._blocked_form.cache_clear()
    table._BLOCKED_ENTRIES = 0
    assert step.groups is not None   # a table with weights: its pairs are value x weight
    atoms = np.random.default_rng(2).uniform(-1.0, 1.0, (max(slots.max() for *_, slots in step.group_levels) + 1, 1))

    def dots_and_sums(size):
        m = np.random.default_rng(3).uniform(-1.0, 1.0, (step.moments, size))
        evaluate = functools.partial(table._table_sum, step, batch=(size,), dtype=np.float64)
        expression = str(jax.make_jaxpr(evaluate)(m, np.broadcast_to(atoms, (len(atoms), size))))
        return expression.count("dot_general"), np.asarray(evaluate(m, np.broadcast_to(atoms, (len(atoms), size))))

    blocks, _ = table._blocked_form(step)
    assert dots_and_sums(table._BLOCKED_BATCH - 1)[0] == 1
    count, blocked = dots_and_sums(table._BLOCKED_BATCH)
    assert count == len(blocks) > 1
    table._BLOCKED_BATCH = 10 ** 9
    assert np.allclose(dots_and_sums(len(blocked[0]))[1], blocked, rtol=1e-14, atol=1e-14 * np.abs(blocked).max())


def test_jax_gathering_table_step_second_derivatives_are_the_dense_forms(tmp_path):
    """The gathering form's reverse mode is a rule of its own (row sums of the transposed table, carried by
    custom_linear_solve, whose derivative in the weights comes through its matrix): forward over reverse,
    jax.hessian and reverse over reverse of a step with weights (the unicycle's inputs) and of a 5-step
    propagate equal the dense form's (differentiated by JAX itself) to 1e-12."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jnp = jax.numpy
    system = system_of(SPECS["unicycle_inputs"], Options())
    gathering, dense = (generated(system, tmp_path, "jax", "table")[0] for _ in range(2))
    gathering._DENSE_ENTRIES = 0
    assert gathering._dense_form(gathering._STEP) is None and dense._dense_form(dense._STEP) is not None
    m0, inputs, _ = problem(gathering, np.random.default_rng(13), BATCH)
    u = inputs["inputs"][:5]

    def derivatives(module):
        def loss(m, v):
            return jnp.sum(module.propagate(m, 5, v)[-1] ** 2)
        hvp = jax.jvp(jax.grad(loss, argnums=1), (m0, u), (jnp.ones_like(m0), jnp.ones_like(u)))[1]
        hessian = jax.hessian(lambda v: jnp.sum(module.step(m0[0], v) ** 3))(u[0, 0])
        twice = jax.jacrev(jax.jacrev(lambda m: jnp.sum(module.step(m, u[0, 0]) ** 3)))(m0[0])
        return hvp, hessian, twice

    for got, want in zip(derivatives(gathering), derivatives(dense)):
        assert np.max(np.abs(np.asarray(got) - want)) <= 1e-12 * np.max(np.abs(want))


def test_jax_product_levels_rule_is_jaxs_own_derivative(tmp_path):
    """The product levels' reverse-mode rule (_product_values: custom_linear_solve, backward substitution
    by scatter-adds) against JAX's own differentiation of the same levels (_built_values), on the central
    car to order 4 (7 levels): the values to the bit, the vector-Jacobian and Jacobian-vector products and
    a second derivative (forward over reverse) to 1e-14 of their scale."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jnp = jax.numpy
    order4 = re.sub(r"^moments: .*$", "moments: [{order: 4, of: [x, y]}]", SPECS["dubins"], flags=re.M)
    table, _ = generated(system_of(order4, Options(central=True)), tmp_path, "jax", "table")
    step = table._STEP
    rng = np.random.default_rng(17)
    values = jnp.asarray(np.concatenate([rng.uniform(-1, 1, (step.moments, 8)), np.ones((1, 8))]))
    weights = jnp.asarray(rng.uniform(-1, 1, (step.values, 8)))
    direction = jnp.asarray(rng.uniform(-1, 1, values.shape))

    def ours(v):
        return table._product_values(step, v)

    def own(v):
        return table._built_values(step, v)

    assert np.array_equal(jax.jit(ours)(values), jax.jit(own)(values))
    for derivative in (lambda f: jax.grad(lambda v: jnp.sum(f(v) * weights))(values),
                       lambda f: jax.jvp(f, (values,), (direction,))[1],
                       lambda f: jax.jvp(jax.grad(lambda v: jnp.sum(f(v) ** 2 * weights)), (values,), (direction,))[1]):
        got, want = np.asarray(jax.jit(lambda: derivative(ours))()), np.asarray(jax.jit(lambda: derivative(own))())
        assert np.max(np.abs(got - want)) <= 1e-14 * np.max(np.abs(want)), np.max(np.abs(got - want))
