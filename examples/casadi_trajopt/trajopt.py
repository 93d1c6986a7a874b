"""Chance-constrained trajectory optimisation with IPOPT (through CasADi) on the exact moments of a steered car.

    pip install -e '.[casadi]'
    python examples/casadi_trajopt/trajopt.py [--epsilon 0.05] [--samples 100000] [--seed 0] [--no-discs] [--no-mpc]
                                              [--disc-steps 20] [--compiled-hessian [--hessian-cache DIR]]
                                              [--fast-barrier]

The car is examples/jax_trajopt/car.yaml (the same car, goal, wall, epsilon and horizon as the JAX example),
compiled with `--lang casadi`: its `propagate` is a Function.mapaccum over the exact moment step, and its
`halfspace_risk` the Cantelli bound of each step. The plan minimises

    |E[p_T] - GOAL|^2 + EFFORT * mean(u^2)   subject to   sum_t Cantelli_t(u) <= epsilon   (Boole over steps)

as one nonlinear program solved by IPOPT with exact derivatives: the risk bound is an inequality constraint,
not a penalty, so it holds at the optimum to IPOPT's tolerance (1e-10 here). A second problem plans around
a disc obstacle with the polynomial constraint of car_discs.yaml (r^2 - |p - o|^2 > 0 is a violation; its
mean and variance come from moments up to order 4). A receding-horizon run re-solves the wall problem from
the propagated moments at every step, warm-started from the previous solution, and reports each solve's
time. `--compiled-hessian` gives IPOPT the wall problem's exact Hessian of the Lagrangian as C compiled by
gcc -O1 (compiled_hessian: once, about 80 s of CPU, cached on disk keyed by the NLP), which roughly halves
the solve's CPU time; `--fast-barrier` leaves IPOPT's barrier subproblems sooner (28 iterations instead of
48). Every plan is checked by Monte Carlo of the original, un-lifted car (treeringc.tools.simulate, which
samples the spec's own laws and applies its updates as written).
"""
from __future__ import annotations

import argparse
import functools
import hashlib
import importlib.util
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Optional, Sequence, Tuple

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
CAR_SPEC = ROOT / "examples" / "jax_trajopt" / "car.yaml"
DISC_SPEC = HERE / "car_discs.yaml"
STEPS = 20                         # 5 s at dt = 0.25, as in the JAX example
GOAL = (4.0, 1.0)                  # just below the wall: the chance constraint is active
WALL = 1.2                         # violation when y > WALL (a . p + b > 0 with a = (0, 1), b = -WALL)
EFFORT = 0.02
DISC_STEPS = STEPS                 # 5 s, as the wall problem (its 143 moments make each step 40x the wall's)
DISC_GOAL = (3.0, 0.0)             # straight ahead, behind the disc
DISCS = ((1.5, 0.0, 0.4),)         # (ox, oy, r): a disc on the straight line to DISC_GOAL
INPUT_BOUND = (1.0, 2.0)           # |u_a| <= 1 m/s^2, |u_w| <= 2 rad/s for the disc problem
IPOPT = {"print_level": 0, "sb": "yes", "tol": 1e-10, "constr_viol_tol": 1e-10, "max_iter": 500}
# IPOPT leaves a barrier subproblem when its error is below barrier_tol_factor * mu; at the default 10 the wall
# problem spends 26 iterations at mu = 2e-6 zigzagging (the bound is not convex). 60 was best of a sweep over
# 20..1e4 (30..100 give 28-34 iterations; 20 and >= 150 give 60 or more): the same optima at epsilon 0.02, 0.05,
# 0.1, 0.2 in fewer or as many iterations, and a better local optimum at 0.01. Tuned on this problem: opt-in.
FAST_BARRIER = (("barrier_tol_factor", 60.0),)
HESSIAN_BLOCKS = 8                 # C functions of ~30k instructions: gcc -O1's time grows faster than their size
# gcc -O1 compiles the wall problem's Hessian (~230k instructions of straight-line arithmetic in 8 blocks) in
# 80-85 s of CPU and runs it in 0.55 ms a call, against 1.1 ms in CasADi's virtual machine. Measured instead:
# clang -O0 compiles it in 7 s but runs it in 1.3 ms (slower than the virtual machine: every value goes through
# the stack); clang -O1 did not finish in 15 minutes; -O2 costs gcc 1.6x the time of -O1.
HESSIAN_COMPILER = ("gcc", "-O1")
HESSIAN_CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "treeringc" / "casadi_hessians"
_imports = itertools.count()


def load_model(spec: Path = CAR_SPEC, generated_dir: Optional[Path] = None) -> ModuleType:
    """Compile `spec` to CasADi with the treeringc API (raw moments, as the JAX example runs them) and import it."""
    import treeringc
    from treeringc.build.writer import plan, write

    options = treeringc.Options(central=False)
    (generated,) = treeringc.render(treeringc.build_system(treeringc.load_spec(str(spec)), options), "casadi",
                                    options=options)
    directory = Path(generated_dir) if generated_dir is not None else HERE / "generated"
    write(plan([generated], str(directory)))
    module_spec = importlib.util.spec_from_file_location(f"casadi_trajopt_{next(_imports)}", directory / generated.name)
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    return module


@dataclass(frozen=True)
class Plan:
    inputs: np.ndarray          # (steps, 2): u_a, u_w per step
    risk_bound: float           # the Boole sum of the per-step bounds
    miss: float                 # |E[p_T] - goal|
    objective: float
    seconds: float              # IPOPT's wall time for this solve
    cpu_seconds: float          # and the process's CPU time in it (what a loaded machine does not inflate)
    iterations: int
    status: str
    mean: np.ndarray            # (steps + 1, 2) E[x], E[y]


@dataclass(frozen=True)
class Problem:
    """One chance-constrained NLP, built once: decision u (2 x steps); parameters the start moments, the risk
    budget and two masks over the steps (`active`: steps still to plan; `final`: one-hot at the last of them),
    so the receding-horizon run re-uses the solver for every shorter remaining horizon."""

    solver: object
    plan_of: object             # casadi.Function: (u, parameters) -> (risk bound, means)
    goal: Tuple[float, float]
    steps: int
    seconds_to_build: float
    hessian: Optional["CompiledHessian"] = None     # when IPOPT's Hessian is compiled C (build_problem)


def _risks_wall(car, trajectory):
    import casadi as ca

    return ca.horzcat(*[car.halfspace_risk(trajectory[:, t], [0.0, 1.0], -WALL)
                        for t in range(1, trajectory.shape[1])])


def _risks_discs(car, trajectory):
    """Per step, the Boole sum over the discs of the Cantelli bound of the disc constraint, mapped over steps."""
    import casadi as ca

    m = ca.SX.sym("m", car.N_MOMENTS)
    per_step = ca.Function("disc_risk", [m], [sum(car.risk(m, "disc", ox=ox, oy=oy, r=r) for ox, oy, r in DISCS)])
    return per_step.map(trajectory.shape[1] - 1)(trajectory[:, 1:])


@dataclass(frozen=True)
class CompiledHessian:
    """The exact Hessian of the Lagrangian of one NLP as compiled C, in IPOPT's form for nlpsol's `hess_lag`."""

    function: object            # casadi.Function (x, p, lam_f, lam_g) -> (triu_hess_gamma_x_x)
    library: Path
    cached: bool                # found on disk: nothing was generated or compiled in this call
    seconds: float              # wall time of this call (generating and compiling on a miss, loading on a hit)
    compile_seconds: float      # wall time of the call that compiled it (this one, or an earlier one)
    compiler_cpu_seconds: float  # the compiler's CPU time in that call
    compiler: Tuple[str, ...]   # and its command (HESSIAN_COMPILER)


def _nlp_digest(nlp: dict, blocks: int, compiler: Sequence[str]) -> str:
    """What the compiled Hessian depends on: the NLP itself (its expanded SX functions, serialised), CasADi's
    version, the split and the compiler with its flags."""
    import casadi as ca

    oracle = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).expand()
    version = subprocess.run([compiler[0], "--version"], capture_output=True, text=True, check=True).stdout
    key = "\n".join([oracle.serialize(), ca.__version__, str(blocks), " ".join(compiler), version.split("\n")[0]])
    return hashlib.sha256(key.encode()).hexdigest()[:20]


def _hessian_blocks(nlp: dict, blocks: int):
    """The upper triangle of the Lagrangian's Hessian as SX, split by columns into `blocks` Functions (each
    computes its own columns' nonzeros, in order): the whole Hessian as one C function of ~200k instructions
    takes gcc -O1 minutes, about 3.5x the time of the same code in functions of ~30k."""
    import casadi as ca

    oracle = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).expand()
    x, p = ca.SX.sym("x", nlp["x"].sparsity()), ca.SX.sym("p", nlp["p"].sparsity())
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", nlp["g"].sparsity())
    f, g = oracle(x, p)
    hessian = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])
    columns = np.array(hessian.sparsity().get_col())
    pieces = []
    for k, group in enumerate(np.array_split(np.arange(hessian.size2()), blocks)):
        nonzeros = [int(i) for i in np.flatnonzero(np.isin(columns, group))]
        pieces.append(ca.Function(f"hessian_block{k}", [x, p, lam_f, lam_g],
                                  [ca.vertcat(*[hessian.nz[i] for i in nonzeros])],
                                  ["x", "p", "lam_f", "lam_g"], ["h"]))
    return hessian.sparsity(), pieces


def compiled_hessian(nlp: dict, cache: Path = HESSIAN_CACHE, blocks: int = HESSIAN_BLOCKS,
                     compiler: Optional[Sequence[str]] = None) -> CompiledHessian:
    """The Lagrangian's exact Hessian of `nlp` ({x, p, f, g}) compiled once (HESSIAN_COMPILER) into a library under
    `cache`, named by the digest of the NLP (so a changed model, problem or compiler compiles anew), and loaded
    from there on every later call. The blocks compile two at a time; `compiler` (the command and its flags)
    defaults to HESSIAN_COMPILER."""
    import casadi as ca

    started = time.perf_counter()
    compiler = tuple(HESSIAN_COMPILER if compiler is None else compiler)
    digest = _nlp_digest(nlp, blocks, compiler)
    library, pattern = cache / f"hessian_{digest}.so", cache / f"hessian_{digest}.sparsity"
    record = cache / f"hessian_{digest}.json"
    cached = library.exists() and pattern.exists() and record.exists()
    if not cached:
        cache.mkdir(parents=True, exist_ok=True)
        sparsity, pieces = _hessian_blocks(nlp, blocks)
        with tempfile.TemporaryDirectory(dir=cache) as work:
            sources = []
            for piece in pieces:
                generator = ca.CodeGenerator(f"{piece.name()}.c")
                generator.add(piece)
                generator.generate(work + "/")
                sources.append(Path(work) / f"{piece.name()}.c")
            before = os.times()
            running = []
            for source in sources:               # two compilers at a time: one per core of a small machine
                if len(running) == 2:
                    _wait(running.pop(0))
                running.append(subprocess.Popen([*compiler, "-fPIC", "-c", str(source), "-o",
                                                 str(source.with_suffix(".o"))]))
            for process in running:
                _wait(process)
            linked = Path(work) / "hessian.so"
            _wait(subprocess.Popen([compiler[0], "-shared", "-o", str(linked)]
                                   + [str(s.with_suffix(".o")) for s in sources]))
            after = os.times()
            compiler_seconds = ((after.children_user - before.children_user)
                                + (after.children_system - before.children_system))
            Path(work, "pattern").write_text(sparsity.serialize())
            os.replace(Path(work, "pattern"), pattern)
            os.replace(linked, library)
            Path(work, "record").write_text(json.dumps({"compile_seconds": time.perf_counter() - started,
                                                        "compiler_cpu_seconds": compiler_seconds,
                                                        "compiler": list(compiler)}))
            os.replace(Path(work, "record"), record)     # last: a record on disk means a complete entry
    sparsity = ca.Sparsity.deserialize(pattern.read_text())
    parts = [ca.external(f"hessian_block{k}", str(library)) for k in range(blocks)]
    arguments = [ca.MX.sym("x", nlp["x"].sparsity()), ca.MX.sym("p", nlp["p"].sparsity()), ca.MX.sym("lam_f"),
                 ca.MX.sym("lam_g", nlp["g"].sparsity())]
    function = ca.Function("hessian_compiled", arguments,
                           [ca.MX(sparsity, ca.vertcat(*[part(*arguments) for part in parts]))],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    compiled = json.loads(record.read_text())
    return CompiledHessian(function, library, cached, time.perf_counter() - started, compiled["compile_seconds"],
                           compiled["compiler_cpu_seconds"], tuple(compiled["compiler"]))


def _wait(process) -> None:
    if process.wait() != 0:
        raise RuntimeError(f"the compiler failed: {' '.join(process.args)}")


def build_problem(car, risks_of, goal, steps: int, expand: bool, jit: bool = False,
                  hessian_cache: Optional[Path] = None, ipopt: Tuple[Tuple[str, object], ...] = ()) -> Problem:
    """The NLP of `car` over `steps` towards `goal` with the per-step risks `risks_of(car, trajectory)` summed
    into the bound. `expand` turns the whole NLP into one SX graph, which evaluates fastest but whose exact
    Hessian takes long to build for a large basis; otherwise IPOPT's derivatives run through the mapaccum.
    `jit` compiles the NLP's functions to C with the system's compiler first (minutes of gcc for the wall
    problem's Hessian, then each IPOPT iteration runs compiled code). `hessian_cache` gives IPOPT the exact
    Hessian of the Lagrangian compiled to C instead (compiled_hessian: 80 s of gcc -O1 the first time,
    then loaded from that directory). `ipopt` adds options to IPOPT above (pairs, hashable for the caches),
    e.g. FAST_BARRIER."""
    import casadi as ca

    started = time.perf_counter()
    u = ca.MX.sym("u", 2, steps)
    m0, budget = ca.MX.sym("m0", car.N_MOMENTS), ca.MX.sym("budget")
    active, final = ca.MX.sym("active", 1, steps), ca.MX.sym("final", 1, steps)
    trajectory = car.propagate(m0, inputs=u)
    means = ca.horzcat(*[car.mean(trajectory[:, t]) for t in range(steps + 1)])
    bound = ca.dot(active, risks_of(car, trajectory))
    miss = ca.dot(final, ca.sum1((means[:, 1:] - ca.DM(goal)) ** 2))
    objective = miss + EFFORT * ca.dot(active, ca.sum1(u ** 2)) / (2 * steps)
    parameters = ca.vertcat(m0, budget, active.T, final.T)
    nlp = {"x": ca.vec(u), "p": parameters, "f": objective, "g": bound - budget}
    options = {"expand": expand, "print_time": False, "ipopt": {**IPOPT, **dict(ipopt)}}
    if jit:
        options.update(jit=True, compiler="shell", jit_options={"flags": ["-O1"], "verbose": False})
    hessian = None
    if hessian_cache is not None:
        hessian = compiled_hessian(nlp, Path(hessian_cache))
        options["hess_lag"] = hessian.function
    solver = ca.nlpsol("trajopt", "ipopt", nlp, options)
    plan_of = ca.Function("plan_of", [ca.vec(u), parameters], [bound, means, objective])
    return Problem(solver, plan_of, goal, steps, time.perf_counter() - started, hessian)


def wall_problem(car, jit: bool = False, hessian_cache: Optional[Path] = None, steps: int = STEPS,
                 ipopt: Tuple[Tuple[str, object], ...] = ()) -> Problem:
    return _wall_problem(car, jit, hessian_cache, steps, tuple(ipopt))


@functools.lru_cache(maxsize=8)
def _wall_problem(car, jit, hessian_cache, steps, ipopt) -> Problem:  # one cache key, however it is called
    return build_problem(car, _risks_wall, GOAL, steps, expand=True, jit=jit, hessian_cache=hessian_cache,
                         ipopt=ipopt)


@functools.lru_cache(maxsize=4)
def disc_problem(car, steps: int = DISC_STEPS) -> Problem:
    """An MX graph over the mapaccum, not expanded: IPOPT's exact Hessian then runs through the mapped step's
    own (SX) derivatives, built in seconds, where the Hessian of the expanded SX graph of 143 moments x 20
    steps takes a minute to build."""
    return build_problem(car, _risks_discs, DISC_GOAL, steps, expand=False)


def solve(problem: Problem, m0, epsilon: float, first: int = 0, guess=None, duals=None,
          bounds: Optional[Sequence[float]] = None):
    """Solve for the steps first..steps-1 from the moments m0 at step `first` (the last `first` columns of u are
    fixed to 0 and masked out); returns (Plan of the remaining steps, the solution for warm starts)."""
    import casadi as ca

    steps = problem.steps
    remaining = steps - first          # the remaining horizon runs in the first `remaining` columns of u
    active = np.r_[np.ones(remaining), np.zeros(first)]
    final = np.zeros(steps)
    final[remaining - 1] = 1.0
    parameters = ca.vertcat(m0, epsilon, active, final)
    limit = np.full((2, steps), np.inf) if bounds is None else np.array(bounds, dtype=float)[:, None] * np.ones(steps)
    limit[:, remaining:] = 0.0          # the masked steps are fixed (IPOPT removes fixed variables)
    arguments = {"p": parameters, "ubg": 0.0, "lbx": ca.vec(ca.DM(-limit)), "ubx": ca.vec(ca.DM(limit)),
                 "x0": 0.0 if guess is None else guess}
    if duals is not None:
        arguments.update(lam_x0=duals[0], lam_g0=duals[1])
    started, cpu_started = time.perf_counter(), time.process_time()
    solution = problem.solver(**arguments)
    seconds, cpu_seconds = time.perf_counter() - started, time.process_time() - cpu_started
    stats = problem.solver.stats()
    bound, means, objective = problem.plan_of(solution["x"], parameters)
    inputs = np.asarray(ca.reshape(solution["x"], 2, steps)).T[:remaining]
    means = np.asarray(means).T[:remaining + 1]
    plan = Plan(inputs, float(bound), float(np.linalg.norm(means[-1] - np.asarray(problem.goal))), float(objective),
                seconds, cpu_seconds, int(stats["iter_count"]), str(stats["return_status"]), means)
    return plan, solution


def optimise_wall(car, epsilon: float, jit: bool = False, hessian_cache: Optional[Path] = None,
                  steps: int = STEPS, ipopt: Tuple[Tuple[str, object], ...] = ()) -> Plan:
    return solve(wall_problem(car, jit, hessian_cache, steps, ipopt), car.initial_moments(), epsilon)[0]


def optimise_discs(car, epsilon: float, steps: int = DISC_STEPS) -> Plan:
    """From a detour that passes above the disc (turn left for the first quarter of the steps, right for the
    middle half, left again): IPOPT needs a start whose mean path stays out of the disc, where the bound of
    a step is 1 and flat."""
    import casadi as ca

    quarter = steps // 4
    guess = np.zeros((2, steps))
    guess[1] = np.r_[[1.0] * quarter, [-1.0] * (steps - 2 * quarter), [1.0] * quarter]
    return solve(disc_problem(car, steps), car.initial_moments(), epsilon, guess=ca.vec(ca.DM(guess)),
                 bounds=INPUT_BOUND)[0]


@dataclass(frozen=True)
class RecedingHorizon:
    inputs: np.ndarray          # (STEPS, 2): the first input of each solve, applied
    risk_bound: float           # the Boole sum over the applied steps, from the propagated moments
    miss: float
    seconds: Tuple[float, ...]  # per solve
    iterations: Tuple[int, ...]


def receding_horizon(car, epsilon: float, hessian_cache: Optional[Path] = None,
                     ipopt: Tuple[Tuple[str, object], ...] = ()) -> RecedingHorizon:
    """Re-solve the wall problem at every step from the propagated moments (no measurements: the moments are
    the state), with the risk budget left (epsilon minus the bounds of the steps taken), warm-started from
    the previous solution shifted by one step, and apply its first input."""
    import casadi as ca

    problem = wall_problem(car, hessian_cache=hessian_cache, ipopt=ipopt)
    m = car.initial_moments()
    spent, applied, seconds, iterations = 0.0, [], [], []
    guess, duals = None, None
    for k in range(STEPS):
        plan, solution = solve(problem, m, epsilon - spent, first=k, guess=guess, duals=duals)
        seconds.append(plan.seconds)
        iterations.append(plan.iterations)
        u = plan.inputs[0]
        applied.append(u)
        m = car.step(m, u)
        spent += float(car.halfspace_risk(m, [0.0, 1.0], -WALL))
        x = np.asarray(ca.reshape(solution["x"], 2, STEPS))
        guess = ca.vec(ca.DM(np.c_[x[:, 1:], np.zeros((2, 1))]))       # shifted: the first input is spent
        lam_x = np.asarray(ca.reshape(solution["lam_x"], 2, STEPS))
        duals = (ca.vec(ca.DM(np.c_[lam_x[:, 1:], np.zeros((2, 1))])), solution["lam_g"])
    inputs = np.array(applied)
    trajectory = car.propagate(car.initial_moments(), inputs=inputs.T)
    risk = float(sum(car.halfspace_risk(trajectory[:, t], [0.0, 1.0], -WALL) for t in range(1, STEPS + 1)))
    miss = float(np.linalg.norm(np.asarray(car.mean(trajectory[:, -1])).ravel() - np.asarray(GOAL)))
    return RecedingHorizon(inputs, risk, miss, tuple(seconds), tuple(iterations))


def simulate(spec_path: Path, inputs: np.ndarray, samples: int, seed: int) -> dict:
    """Monte Carlo of the spec's un-lifted car (treeringc.tools.simulate): {state: (steps + 1, samples)}."""
    import treeringc
    from treeringc.tools.simulate import Scenario, sample_paths

    spec = treeringc.load_spec(str(spec_path))
    paths = sample_paths(spec, Scenario(steps=len(inputs), inputs=np.asarray(inputs)), samples,
                         np.random.default_rng(seed))
    rows = [state for _, state in paths]
    return {name: np.array([row[name] for row in rows]) for name in rows[0]}


def wall_frequency(paths: dict) -> float:
    """Fraction of sample paths that touch the wall at some step 1..STEPS."""
    return float(np.mean(np.any(paths["y"][1:] >= WALL, axis=0)))


def disc_frequency(paths: dict) -> float:
    """Fraction of sample paths inside some disc at some step 1..STEPS."""
    inside = np.zeros(paths["x"].shape[1], bool)
    for ox, oy, r in DISCS:
        inside |= np.any((paths["x"][1:] - ox) ** 2 + (paths["y"][1:] - oy) ** 2 < r * r, axis=0)
    return float(np.mean(inside))


def _checked(plan_bound: float, frequency: float, samples: int, epsilon: float) -> bool:
    error = np.sqrt(max(frequency * (1 - frequency), 1.0 / samples) / samples)
    print(f"  Monte Carlo ({samples} paths of the un-lifted car): P(violation) = {frequency:.4f} +- {error:.4f}")
    return plan_bound <= epsilon + 1e-8 and frequency <= plan_bound + 3 * error


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--epsilon", type=float, default=0.05, help="chance constraint (default 0.05)")
    parser.add_argument("--samples", type=int, default=100_000, help="Monte Carlo sample paths")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-discs", action="store_true", help="skip the disc-obstacle problem")
    parser.add_argument("--no-mpc", action="store_true", help="skip the receding-horizon run")
    parser.add_argument("--disc-steps", type=int, default=DISC_STEPS,
                        help=f"horizon of the disc problem (default {DISC_STEPS})")
    parser.add_argument("--generated", type=Path, default=None, help="where to write the generated modules")
    parser.add_argument("--compiled-hessian", action="store_true", help="the wall problem's exact Hessian compiled "
                        "to C (80 s of gcc -O1 on the first run, then loaded from --hessian-cache)")
    parser.add_argument("--hessian-cache", type=Path, default=HESSIAN_CACHE,
                        help=f"where compiled Hessians are kept, keyed by the NLP (default {HESSIAN_CACHE})")
    parser.add_argument("--fast-barrier", action="store_true", help="IPOPT's barrier_tol_factor 60 instead of 10 "
                        "for the wall problem (FAST_BARRIER: 28 iterations instead of 48 at epsilon 0.05)")
    args = parser.parse_args(argv)

    car = load_model(CAR_SPEC, args.generated)
    cache = args.hessian_cache if args.compiled_hessian else None
    ipopt = FAST_BARRIER if args.fast_barrier else ()
    problem = wall_problem(car, hessian_cache=cache, ipopt=ipopt)
    plan = optimise_wall(car, args.epsilon, hessian_cache=cache, ipopt=ipopt)
    if problem.hessian is not None:
        print(f"compiled Hessian: {'loaded from' if problem.hessian.cached else 'compiled into'} "
              f"{problem.hessian.library} (compiled in {problem.hessian.compile_seconds:.1f} s, "
              f"{' '.join(problem.hessian.compiler)} {problem.hessian.compiler_cpu_seconds:.1f} s CPU)")
    print(f"wall: IPOPT {plan.status} in {plan.iterations} iterations, {plan.seconds:.2f} s "
          f"({plan.cpu_seconds:.2f} s CPU) (NLP built in {problem.seconds_to_build:.2f} s): "
          f"|E[p_T] - goal| = {plan.miss:.3f}, "
          f"objective {plan.objective:.4f}")
    print(f"  chance constraint: bound {plan.risk_bound:.10f} <= epsilon = {args.epsilon}")
    ok = plan.status == "Solve_Succeeded" and _checked(
        plan.risk_bound, wall_frequency(simulate(CAR_SPEC, plan.inputs, args.samples, args.seed)),
        args.samples, args.epsilon)
    if not args.no_discs:
        discs = load_model(DISC_SPEC, args.generated)
        disc_plan = optimise_discs(discs, args.epsilon, args.disc_steps)
        print(f"disc: IPOPT {disc_plan.status} in {disc_plan.iterations} iterations, {disc_plan.seconds:.2f} s "
              f"({disc_plan.cpu_seconds:.2f} s CPU) "
              f"(NLP built in {disc_problem(discs, args.disc_steps).seconds_to_build:.2f} s, {discs.N_MOMENTS} "
              f"moments x {args.disc_steps} steps): |E[p_T] - goal| = {disc_plan.miss:.3f}")
        print(f"  chance constraint: bound {disc_plan.risk_bound:.10f} <= epsilon = {args.epsilon}")
        ok &= disc_plan.status == "Solve_Succeeded" and _checked(
            disc_plan.risk_bound,
            disc_frequency(simulate(DISC_SPEC, disc_plan.inputs, args.samples, args.seed + 1)), args.samples,
            args.epsilon)
    if not args.no_mpc:
        run = receding_horizon(car, args.epsilon, cache, ipopt)
        times = np.array(run.seconds)
        print(f"receding horizon: {len(times)} warm-started solves, per solve median {1e3 * np.median(times):.1f} ms, "
              f"max {1e3 * times.max():.1f} ms (first {1e3 * times[0]:.1f} ms), iterations {list(run.iterations)}")
        print(f"  applied plan: bound {run.risk_bound:.10f}, |E[p_T] - goal| = {run.miss:.3f}; "
              f"largest input change from the one-shot plan {np.max(np.abs(run.inputs - plan.inputs)):.1e}")
        ok &= run.risk_bound <= args.epsilon + 1e-8
    print("OK" if ok else "FAILED: a bound or a Monte Carlo check does not hold")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
