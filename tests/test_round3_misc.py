"""Hardening round 3 (issue 30): one time budget over every phase, signals during the exact SDE step,
parameters in a constraint's trigonometric offset, messages, constraint names, and the progress line.

The budget tests do not depend on the machine's speed where they can: a budget already spent when a phase
starts must stop that phase, and a case that takes seconds must stop soon after a fraction of a second.
"""
from __future__ import annotations

import ctypes
import io
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from fractions import Fraction
from math import comb

import mpmath
import numpy as np
import pytest
from click.testing import CliRunner

from conftest import ROOT, import_generated, system_of
from treeringc import budget, render
from treeringc.cli import main
from treeringc.errors import NoClosureError, SpecError
from treeringc.laws.distributions import _trig_expansion
from treeringc.options import Budget
from treeringc.pipeline import Options, compile_loaded
from treeringc.progress import CLEAR_LINE, CompletionProgress
from treeringc.frontend.spec import load_spec_text


def _spec(text: str):
    return load_spec_text(text.encode(), "test.yaml", Options().limits)


def _budget_stop(text: str, seconds: float, **budget_fields) -> tuple:
    """(message, CPU seconds taken) of compiling `text` to Python within `seconds` (of the wall clock, as
    --max-seconds counts). The work done after the budget ran out is what the callers bound, so they read
    this process's CPU time: on a quiet machine the same as the wall time, while under load (the suite's other
    worker, CI's neighbours) the wall clock also counts the time other processes had the cores (6.1 s against
    a bound of 6 in one loaded run of the suite)."""
    options = Options(budget=Budget(max_seconds=seconds, **budget_fields))
    started = time.process_time()
    with pytest.raises(NoClosureError) as caught:
        with budget.running(seconds):
            compile_loaded(_spec(text), "python", options)
    return caught.value.format(), time.process_time() - started


def _said_the_budget(message: str, seconds: float) -> None:
    assert f"({seconds:g} s, --max-seconds)" in message or f"within {seconds:g} seconds" in message, message
    assert "no finite moment closure" not in message and "keeps growing" not in message, message


def _spent():
    """A running compile whose budget has already run out."""
    context = budget.running(1e-9)
    context.__enter__()
    time.sleep(0.002)
    return context


# --- the budget ------------------------------------------------------------------------------------------

def test_check_does_nothing_outside_a_compile():
    budget.check("anything")                    # a phase called on its own has no budget


def test_a_spent_budget_stops_the_matrix_exponential():
    from treeringc.algebra.generator import _expm

    context = _spent()
    try:
        with pytest.raises(budget.BudgetExceeded) as caught:
            _expm({(0, 0): mpmath.mpf(1), (0, 1): mpmath.mpf(2)}, 2)
    finally:
        context.__exit__(None, None, None)
    assert ("the compile did not finish within the time budget (1e-09 s, --max-seconds): stopped while taking "
            "the matrix exponential of the 2x2 moment ODE") in caught.value.format()


def test_the_exponential_squares_a_row_at_a_time_with_the_same_integers():
    from treeringc.algebra.generator import _square

    rng = np.random.default_rng(3)
    matrix = np.array([[int(v) << 200 for v in row] for row in rng.integers(-5, 6, (7, 7))], dtype=object)
    matrix[2] = 0
    assert (_square(matrix, "squaring", None) == matrix.dot(matrix)).all()


def test_a_spent_budget_stops_the_trigonometric_expansion_and_rendering():
    system = system_of(ROOT / "specs" / "dubins.yaml")
    context = _spent()
    try:
        with pytest.raises(budget.BudgetExceeded, match="stopped while expanding cos"):
            _trig_expansion(((Fraction(64), 64, 0),))
        with pytest.raises(budget.BudgetExceeded, match="stopped while rendering the python code"):
            render(system, "python")
    finally:
        context.__exit__(None, None, None)


def test_cos_power_expansion_is_in_closed_form():
    started = time.monotonic()
    terms = _trig_expansion(((Fraction(1), 64, 0), (Fraction(3), 5, 7)))
    assert time.monotonic() - started < 0.5
    cos64 = _trig_expansion(((Fraction(1), 64, 0),))
    assert cos64[Fraction(0)] == (Fraction(comb(64, 32), 2 ** 64), 0)
    assert cos64[Fraction(64)] == (Fraction(1, 2 ** 64), 0) and len(cos64) == 65
    # sin(a)^2 = 1/2 - e^{2ia}/4 - e^{-2ia}/4; cos(a) sin(a) = sin(2a)/2 = -i/4 e^{2ia} + i/4 e^{-2ia}
    assert _trig_expansion(((Fraction(1), 0, 2),)) == {0: (Fraction(1, 2), 0), 2: (Fraction(-1, 4), 0),
                                                      -2: (Fraction(-1, 4), 0)}
    assert _trig_expansion(((Fraction(1), 1, 1),)) == {2: (0, Fraction(-1, 4)), -2: (0, Fraction(1, 4))}
    assert len(terms) > 1


COS64 = """\
treeringc: 1
name: cos64
states:
  x: x + cos(64*theta)
  theta: theta + w
disturbances:
  w: {dist: normal, mean: 0, std: 0.1}
initial:
  x: 0
  theta: 0
moments: [x, x^2]
"""


def test_cos_64_theta_stops_at_a_budget_it_names():
    with pytest.raises(NoClosureError) as caught:
        system_of(COS64)
    message = caught.value.format()
    assert "stopped at the --max-degree limit (64)" in message and "no finite moment closure" not in message
    message, took = _budget_stop(COS64, 0.5, max_degree=500)
    _said_the_budget(message, 0.5)
    assert took < 6


def test_an_exact_sde_discretisation_stops_at_the_budget():
    text = (ROOT / "specs" / "car_sde.yaml").read_text().replace("moments: [x, y, x*y, x^2, y^2]",
                                                                   "moments: [x^6, y^6]")
    message, took = _budget_stop(text, 0.5)
    _said_the_budget(message, 0.5)
    assert took < 6


def test_a_large_normal_start_stops_at_the_budget():
    n = 30
    states = "".join(f"  x{i}: 0.9*x{i} + w\n" for i in range(n))
    cov = "[" + ", ".join("[" + ", ".join("0.01" if i == j else "0.001" for j in range(n)) + "]"
                          for i in range(n)) + "]"
    text = (f"treeringc: 1\nname: mv\nstates:\n{states}disturbances:\n  w: {{dist: normal, mean: 0, std: 0.1}}\n"
            f"initial:\n  start: {{dist: mvnormal, of: [{', '.join(f'x{i}' for i in range(n))}], "
            f"mean: [{', '.join('0.1' for _ in range(n))}], cov: {cov}}}\n"
            f"moments: [{', '.join(f'x{i}^2' for i in range(n))}]\n")
    message, took = _budget_stop(text, 0.3)
    _said_the_budget(message, 0.3)
    assert took < 8


def test_many_states_stop_at_the_budget():
    n = 1500
    text = ("treeringc: 1\nname: many\nstates:\n" + "".join(f"  x{i}: 0.9*x{i} + w\n" for i in range(n))
            + "disturbances:\n  w: {dist: normal, mean: 0, std: 0.1}\ninitial:\n"
            + "".join(f"  x{i}: 0\n" for i in range(n)) + "moments: [x0]\n")
    message, took = _budget_stop(text, 0.2)
    _said_the_budget(message, 0.2)
    assert took < 8


def test_a_high_degree_constraint_stops_at_the_budget():
    text = COS64.replace("x + cos(64*theta)", "0.9*x + w").replace("moments: [x, x^2]\n", (
        "moments: [x]\nconstraints:\n  big: {violated_if: \"(x + theta)^24 > 1\"}\n")).replace(
        "theta: theta + w", "theta: 0.9*theta + w")
    message, took = _budget_stop(text, 0.5)
    _said_the_budget(message, 0.5)
    assert took < 8


HEAVY_EXPONENTIAL = """
import sys
import numpy as np
from treeringc.algebra import generator
original = generator._square
def heavy(matrix, what, location):
    # The first squaring is handed a matrix of its shape with 2^16-bit entries: the whole product then runs for
    # many seconds on any machine (one numpy call over object arrays would run all of it in C, where Python
    # runs no signal handler), one row entry for milliseconds. Whatever the machine, SIGTERM arrives inside it.
    print("blocked", flush=True)
    original(np.full(matrix.shape, (1 << 65536) - 1, dtype=object), what, location)
    return original(matrix, what, location)
generator._square = heavy
from treeringc import cli
print("ready", flush=True)
sys.exit(cli.run(sys.argv[1:]))
"""


def test_sigterm_during_the_exact_sde_exponential_acts_within_seconds(tmp_path):
    """The squarings of the exponential were one numpy product of object matrices: a C call of minutes, in
    which Python runs no signal handler. A row at a time, SIGTERM acts at once. (dt = 20 makes the exponential
    of the car's small moment ODE take squarings; the hook makes the first one long, not the compile.)"""
    spec = tmp_path / "car.yaml"
    spec.write_text((ROOT / "specs" / "car_sde.yaml").read_text().replace("dt: 0.1", "dt: 20"))
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    process = subprocess.Popen([sys.executable, "-c", HEAVY_EXPONENTIAL, "compile", str(spec), "-o",
                                str(tmp_path / "out"), "--max-seconds", "600"], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().strip() == "ready"
        for line in process.stdout:
            if line.strip() == "blocked":
                break
        assert process.poll() is None, "the compile ended before the exponential"
        sent = time.monotonic()
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=120)
        took = time.monotonic() - sent
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert "terminated by SIGTERM; no output was changed" in stderr
    assert took < 2.5, took
    assert not (tmp_path / "out").exists()


# --- parameters in a constraint's cos offset ---------------------------------------------------------------

HEADING = """\
treeringc: 1
name: heading
parameters: {ph: 0.3}
states:
  x: x + cos(theta)
  theta: theta + w
disturbances:
  w: {dist: normal, mean: 0, std: 0.2}
initial:
  x: 0
  theta: {dist: normal, mean: 0.1, std: 0.1}
moments: [x]
constraints:
  head: {violated_if: "cos(theta + ph) > 0.5"}
"""


def _heading_closed_form(steps: int, ph: float):
    """E[g], Var[g] of g = cos(theta + ph) - 0.5, theta ~ N(0.1, 0.01 + 0.04 steps)."""
    mu, var = 0.1 + ph, 0.01 + 0.04 * steps
    mean = math.cos(mu) * math.exp(-var / 2)
    second = (1 + math.cos(2 * mu) * math.exp(-2 * var)) / 2
    return mean - 0.5, second - mean * mean


@pytest.mark.parametrize("central", [False, True])
def test_a_parameter_in_a_constraints_cos_offset_works_like_a_constant(tmp_path, central):
    module = import_generated(system_of(HEADING, Options(central=central)), tmp_path)
    folded = import_generated(system_of(HEADING.replace("parameters:", "constants:"), Options(central=central)),
                              tmp_path)
    m = module.propagate(module.initial_moments(), 4)[-1]
    assert np.allclose(module.constraint_moments(m, "head"),
                       folded.constraint_moments(folded.propagate(folded.initial_moments(), 4)[-1], "head"),
                       rtol=1e-13, atol=1e-15)
    params = {"ph": 1.1}
    m = module.propagate(module.initial_moments(params=params), 4, params=params)[-1]
    assert np.allclose(module.constraint_moments(m, "head", params=params), _heading_closed_form(4, 1.1),
                       rtol=1e-12, atol=1e-14)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_a_parameter_in_a_constraints_cos_offset_in_c(tmp_path):
    system = system_of(HEADING)
    for generated in render(system, "c"):
        (tmp_path / generated.name).write_text(generated.content)
    (tmp_path / "wrap.c").write_text("""#include "heading.h"
int wrap(const double *params, const double *m, double *out)
{
    heading_coeffs c;
    int code = heading_prepare(params, &c);
    if (code) return code;
    heading_constraint_moments_head(&c, m, 0, &out[0], &out[1]);
    return 0;
}
""")
    sources = sorted(str(p) for p in tmp_path.glob("*.c"))
    subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-Wall", "-Werror", "-o", str(tmp_path / "lib.so"),
                    *sources, "-lm"], check=True, cwd=tmp_path)
    library = ctypes.CDLL(str(tmp_path / "lib.so"))
    module = import_generated(system, tmp_path)
    params = {"ph": 1.1}
    m = np.ascontiguousarray(module.propagate(module.initial_moments(params=params), 4, params=params)[-1])
    out = np.zeros(2)
    pointer = ctypes.POINTER(ctypes.c_double)
    code = library.wrap(np.array([1.1]).ctypes.data_as(pointer), m.ctypes.data_as(pointer),
                        out.ctypes.data_as(pointer))
    assert code == 0
    assert np.allclose(out, _heading_closed_form(4, 1.1), rtol=1e-12, atol=1e-14)


# --- messages and names ----------------------------------------------------------------------------------

def test_a_nested_trigonometric_call_in_a_constraint_is_named_so():
    with pytest.raises(SpecError) as caught:
        system_of(HEADING.replace("cos(theta + ph)", "cos(cos(theta))"))
    message = caught.value.format()
    assert "constraint 'head' has a nested trigonometric call cos(cos(theta))" in message
    assert "non-integer multiple" not in message


def test_constraint_names_that_differ_only_in_case_are_refused():
    text = HEADING.replace('  head: {violated_if: "cos(theta + ph) > 0.5"}\n',
                           '  disc: {violated_if: "x > 1"}\n  Disc: {violated_if: "x > 2"}\n')
    with pytest.raises(SpecError) as caught:
        _spec(text)
    assert caught.value.format().startswith("test.yaml:15:3: error: constraint 'Disc' differs from constraint "
                                            "'disc' only in case")


def test_verify_without_inputs_points_at_the_inputs_key(tmp_path):
    spec = tmp_path / "vi.yaml"
    spec.write_text("treeringc: 1\nname: vi\ninputs: [u]\nstates:\n  x: x + u + w\ndisturbances:\n"
                    "  w: {dist: normal, mean: 0, std: 0.2}\ninitial:\n  x: 0\nmoments: [x]\n")
    result = CliRunner().invoke(main, ["verify", str(spec), "--samples", "100"])
    assert result.exit_code == 2, result.output
    assert result.output.startswith(f"{spec}:3:1: error: the spec has inputs (u)"), result.output
    assert "    3 | inputs: [u]" in result.output


# --- the progress line -----------------------------------------------------------------------------------

class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_the_progress_line_names_each_phase():
    now = [10.0]
    stream = Terminal()
    progress = CompletionProgress(stream, lambda: now[0], delay=0.5, refresh=0.1)
    progress.phase("rendering the code")
    assert stream.getvalue() == ""                         # quick phases show nothing
    now[0] += 1.2
    progress.tick()
    assert stream.getvalue() == f"{CLEAR_LINE}treeringc: rendering the code (1 s)"
    now[0] += 0.2
    progress(3, 9)                                         # TreeRing's counts replace the label in its phase
    assert stream.getvalue().endswith("completing the basis: 9 moments found, 3 expanded, 6 in the frontier")
    now[0] += 0.2
    progress.phase("writing the outputs")
    assert stream.getvalue().endswith("treeringc: writing the outputs (0 s)")


def test_every_phase_of_a_compile_reaches_the_progress_line():
    stream = Terminal()
    progress = CompletionProgress(stream, delay=0.0, refresh=0.0)
    spec = _spec((ROOT / "specs" / "dubins.yaml").read_text())
    compile_loaded(spec, "python", Options(), progress)
    shown = stream.getvalue()
    for label in ("lifting the model", "finding the dependence", "computing the laws' moments",
                  "completing the basis", "assembling the IR", "rendering the code"):
        assert f"treeringc: {label}" in shown, label
