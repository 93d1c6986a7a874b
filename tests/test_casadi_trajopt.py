"""The CasADi trajectory-optimisation example (examples/casadi_trajopt): IPOPT's wall plan meets its Boole-Cantelli
bound as an inequality to 1e-8 with the constraint active, and is a KKT point by the model's own gradients
(the objective's and the bound's are opposite); the disc plan keeps its bound; the Monte Carlo violation frequencies of the
un-lifted car stay below the bounds within sampling error; the receding-horizon run, warm-started from the
propagated moments, applies the one-shot plan again (the problem is time-consistent); the script says OK, with
the disc problem over 8 steps, and (slow) over its full 20 steps."""
from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

ca = pytest.importorskip("casadi")   # CI installs the casadi extra

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "casadi_trajopt"


def _load_example():
    """examples/casadi_trajopt/trajopt.py under its own module name: the JAX example's file is also called
    trajopt.py, and both tests run in one process."""
    spec = importlib.util.spec_from_file_location("casadi_trajopt_example", EXAMPLE / "trajopt.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module        # dataclasses look their module up while the file runs
    spec.loader.exec_module(module)
    return module


trajopt = _load_example()

EPSILON = 0.05
SAMPLES = 20_000


@pytest.fixture(scope="module")
def car(tmp_path_factory):
    return trajopt.load_model(trajopt.CAR_SPEC, tmp_path_factory.mktemp("casadi_trajopt"))


@pytest.fixture(scope="module")
def plan(car):
    return trajopt.optimise_wall(car, EPSILON)


def _gradients(car, plan):
    """The gradients of the objective and of the risk bound at the plan, from CasADi's derivatives of the model
    (not from IPOPT): at a KKT point with the bound active they are opposite (grad f = -lambda grad g)."""
    problem = trajopt.wall_problem(car)
    x = ca.MX.sym("x", 2 * trajopt.STEPS)
    parameters = ca.vertcat(car.initial_moments(), EPSILON, np.ones(trajopt.STEPS), np.eye(trajopt.STEPS)[-1])
    bound, _, objective = problem.plan_of(x, parameters)
    gradients = ca.Function("gradients", [x], [ca.gradient(objective, x), ca.gradient(bound, x)])
    return [np.asarray(g).ravel() for g in gradients(ca.vec(ca.DM(plan.inputs.T)))]


def test_wall_plan_meets_the_bound_as_an_inequality(plan, car):
    assert plan.status == "Solve_Succeeded"
    assert plan.risk_bound <= EPSILON + 1e-8
    assert plan.risk_bound >= EPSILON - 1e-6          # active: the goal is just below the wall
    # re-evaluated from the module's own propagate, outside the NLP
    trajectory = car.propagate(car.initial_moments(), inputs=plan.inputs.T)
    bound = sum(float(car.halfspace_risk(trajectory[:, t], [0.0, 1.0], -trajopt.WALL))
                for t in range(1, trajopt.STEPS + 1))
    assert bound == pytest.approx(plan.risk_bound, rel=1e-12)
    # first-order optimality, checked outside IPOPT: the objective cannot decrease along the constraint
    objective_gradient, bound_gradient = _gradients(car, plan)
    cosine = -objective_gradient @ bound_gradient / (np.linalg.norm(objective_gradient) * np.linalg.norm(bound_gradient))
    assert cosine > 1 - 1e-6


def test_monte_carlo_violations_stay_below_the_bounds(plan):
    paths = trajopt.simulate(trajopt.CAR_SPEC, plan.inputs, SAMPLES, seed=3)
    frequency = trajopt.wall_frequency(paths)
    assert frequency <= plan.risk_bound + 3 * np.sqrt(plan.risk_bound * (1 - plan.risk_bound) / SAMPLES)
    # the simulator is the spec's car: its final mean position is the moments' within 5 standard errors
    final = np.stack([paths["x"][-1], paths["y"][-1]])
    error = final.std(axis=1, ddof=1) / np.sqrt(SAMPLES)
    assert np.all(np.abs(final.mean(axis=1) - plan.mean[-1]) < 5 * error)


def test_receding_horizon_reapplies_the_one_shot_plan(car, plan):
    run = trajopt.receding_horizon(car, EPSILON)
    assert run.risk_bound <= EPSILON + 1e-8
    np.testing.assert_allclose(run.inputs, plan.inputs, atol=1e-6)
    assert len(run.seconds) == trajopt.STEPS and max(run.iterations[1:]) < run.iterations[0]   # warm starts


def _run_script(car, monkeypatch, capsys, tmp_path, *argv):
    models = {trajopt.CAR_SPEC: car}
    original = trajopt.load_model
    monkeypatch.setattr(trajopt, "load_model", lambda spec=trajopt.CAR_SPEC, directory=None:
                        models.get(spec) or original(spec, tmp_path))
    assert trajopt.main(["--samples", "2000", *argv]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-1] == "OK"
    return out


def test_script_runs_and_says_ok(car, monkeypatch, capsys, tmp_path):
    """The script with the disc problem over 8 steps (the default 20 run in the slow test below)."""
    out = _run_script(car, monkeypatch, capsys, tmp_path, "--disc-steps", "8")
    assert "disc: IPOPT Solve_Succeeded" in out and "143 moments x 8 steps" in out
    assert "receding horizon: 20 warm-started solves" in out


@pytest.mark.slow
def test_the_disc_problem_over_the_full_horizon(car, monkeypatch, capsys, tmp_path):
    """The disc problem over the wall problem's 20 steps (exact Hessian through the mapaccum): solved, its
    bound met and the Monte Carlo frequency of the un-lifted car below it (the script's OK)."""
    out = _run_script(car, monkeypatch, capsys, tmp_path, "--no-mpc")
    assert "disc: IPOPT Solve_Succeeded" in out and "143 moments x 20 steps" in out


def _compiled_against_sx(car, cache, steps, sx=None):
    """The compiled Hessian's solve against the SX Hessian's (`sx`: that solve, made already)."""
    sx = sx or trajopt.optimise_wall(car, EPSILON, steps=steps)
    compiled = trajopt.optimise_wall(car, EPSILON, hessian_cache=cache, steps=steps)
    assert sx.status == compiled.status == "Solve_Succeeded"
    np.testing.assert_allclose(compiled.inputs, sx.inputs, rtol=0, atol=1e-8)
    assert abs(compiled.objective - sx.objective) <= 1e-8 and abs(compiled.risk_bound - sx.risk_bound) <= 1e-8
    assert compiled.risk_bound <= EPSILON + 1e-8
    return sx, compiled


def test_the_compiled_hessian_gives_the_sx_optimum_and_is_cached(car, tmp_path):
    """`--compiled-hessian` over 4 steps (seconds of gcc; the 20-step one is the slow test below): IPOPT with the
    Hessian compiled to C lands on the optimum of the SX Hessian's solve to 1e-8, with equal Hessians at a
    random point; a second build of the same NLP loads the library instead of compiling it."""
    cache = tmp_path / "hessians"
    _compiled_against_sx(car, cache, steps=4)
    problem = trajopt.wall_problem(car, hessian_cache=cache, steps=4)
    assert not problem.hessian.cached and problem.hessian.compiler_cpu_seconds > 0
    assert problem.hessian.compiler == trajopt.HESSIAN_COMPILER
    again = trajopt.build_problem(car, trajopt._risks_wall, trajopt.GOAL, 4, expand=True, hessian_cache=cache)
    assert again.hessian.cached and again.hessian.library == problem.hessian.library
    assert len(list(cache.glob("hessian_*.so"))) == 1
    sx = trajopt.wall_problem(car, steps=4).solver.get_function("nlp_hess_l")
    point = [np.random.default_rng(0).normal(size=sx.size_in(i)) for i in range(sx.n_in())]
    reference = np.asarray(ca.densify(sx(*point)))
    np.testing.assert_allclose(np.asarray(ca.densify(again.hessian.function(*point))), reference,
                               rtol=1e-12, atol=1e-12 * np.abs(reference).max())


# The 20-step Hessian's C is compiled at -O0 here: the same generated code, compiled and run, as the documented
# `--compiled-hessian` compiles at HESSIAN_COMPILER (gcc -O1, 60 of this module's 87 CPU-s), whose flags the
# 4-step test above compiles and checks; the optimiser changes the time of a call, not what it computes.
FULL_HORIZON_COMPILER = ("gcc", "-O0")


@pytest.mark.slow
def test_the_compiled_hessian_over_the_full_horizon(car, plan, tmp_path, monkeypatch):
    """The wall problem's 20 steps with the compiled Hessian (at FULL_HORIZON_COMPILER): the optimum of the SX
    path (the `plan` fixture's solve), with the bound on epsilon."""
    monkeypatch.setattr(trajopt, "HESSIAN_COMPILER", FULL_HORIZON_COMPILER)
    cache = tmp_path / "hessians"
    _, compiled = _compiled_against_sx(car, cache, steps=trajopt.STEPS, sx=plan)
    (record,) = cache.glob("hessian_*.json")
    assert json.loads(record.read_text())["compiler"] == list(FULL_HORIZON_COMPILER)
    assert abs(compiled.risk_bound - EPSILON) <= 1e-8


def test_the_fast_barrier_gives_the_default_optimum_in_fewer_iterations(car, plan):
    """`--fast-barrier` (IPOPT's barrier_tol_factor 60) on the 20-step wall problem: the default's optimum to
    1e-8, the bound on epsilon, in fewer iterations."""
    fast = trajopt.optimise_wall(car, EPSILON, ipopt=trajopt.FAST_BARRIER)
    assert fast.status == "Solve_Succeeded" and fast.iterations < plan.iterations
    np.testing.assert_allclose(fast.inputs, plan.inputs, rtol=0, atol=1e-8)
    assert abs(fast.objective - plan.objective) <= 1e-8 and abs(fast.risk_bound - EPSILON) <= 1e-8


def test_the_script_takes_the_fast_barrier_flag(car, plan, monkeypatch, capsys, tmp_path):
    """The documented `--fast-barrier` through the script (`--compiled-hessian` is the tests above: through the
    script it would compile the 20-step Hessian, 80 s of gcc): solved in fewer iterations than the default."""
    out = _run_script(car, monkeypatch, capsys, tmp_path, "--fast-barrier", "--no-discs", "--no-mpc")
    found = re.search(r"wall: IPOPT Solve_Succeeded in (\d+) iterations", out)
    assert found and int(found.group(1)) < plan.iterations
