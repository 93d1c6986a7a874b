"""Every benchmark script runs: each bench/*.py that is a script (it has a `__main__` block) is run here at a
tiny size (its `--smoke` flag or small arguments) so that a change of the compiler's API cannot leave a
script broken unnoticed (issue 29). A new script without an entry in SMOKE fails
`test_every_bench_script_has_a_smoke_entry`.

The scripts run in this process (runpy, as `__main__`, their command line parsed), so that the imports of the
compiler and of JAX are paid once per worker, not once per script (a fresh interpreter importing jax costs
~2 CPU-s); the JAX precision they switch to float64 and the environment they set are restored after each
(the suite's JAX modules switch to float64 when they are collected anyway), except FRESH_INTERPRETER's; their
own subprocesses (compilers, fresh interpreters) see this tree first on PYTHONPATH. The figures they print
at these sizes mean nothing; only that they run to the end (and print, or write what they are asked to) is
checked."""
from __future__ import annotations

import importlib.util
import os
import runpy
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

BENCH = ROOT / "bench"

# script -> (arguments, packages it needs beyond the core, whether it needs gcc). "{tmp}" is a fresh directory,
# "{root}" this checkout (a baseline tree for the scripts that time one).
SMOKE = {
    "bench_batch.py": (["--smoke"], (), True),
    "bench_batch_baseline.py": (["--smoke", "--baseline", "{root}"], (), True),
    "bench_c.py": (["--smoke"], (), True),
    "bench_c_compile.py": (["--orders", "2", "--chunk-sizes", "0", "8", "--runtime-orders", "2", "--rounds", "1"],
                           (), True),
    "bench_casadi.py": (["--smoke"], ("casadi", "jax"), True),
    "bench_cpp_batch.py": (["--smoke", "--baseline", "{root}"], (), True),
    "bench_c_table.py": (["--cases", "car2", "--rounds", "1", "--timeout", "60"], (), True),
    "bench_central.py": (["--trials", "1"], (), True),
    "bench_closure.py": (["--samples", "200", "--systems", "logistic_growth", "--orders", "2"], (), False),
    "bench_closure_sde.py": (["--samples", "200", "--steps", "3", "--max-substeps", "2"], (), False),
    "bench_closure_step.py": (["--systems", "logistic_lognormal", "--order", "2", "--trials", "1", "--baseline",
                               "{root}"], (), True),
    "bench_closure_compile.py": (["--systems", "logistic_growth", "--orders", "2"], (), False),
    "bench_closure_floor.py": (["--systems", "logistic_growth", "logistic_sde"], (), False),
    "bench_compile.py": (["--family", "car", "--orders", "2", "--languages", "python"], (), False),
    "bench_constraints.py": (["--obstacles", "3", "--steps", "3", "--trials", "1"], (), True),
    "bench_dr_rrt.py": (["--smoke"], ("scipy",), False),
    "bench_dr_rrt_risk.py": (["--smoke", "--generated-dir", "{tmp}"], (), False),
    # the 8-chain alone, raw and central, C and C++ (--smoke's cases but car2, whose cost was four more fresh
    # interpreters rendering it as the checkout does: the same path)
    "bench_gcc.py": (["--cases", "chain8", "--cpp", "--checkout-baseline", "{root}", "--rounds", "1"], (), True),
    "bench_jax.py": (["--smoke"], ("jax",), True),
    "bench_jax_dense_accuracy.py": (["--smoke"], ("jax", "mpmath"), False),
    "bench_jax_exponential.py": (["--smoke"], ("jax",), False),
    "bench_jax_trajopt.py": (["--smoke"], ("jax",), False),
    "bench_jax_memory.py": (["--smoke"], ("jax",), False),
    "bench_params.py": (["--trials", "1", "--repeats", "10"], (), True),
    "bench_python_import.py": (["--smoke"], (), True),
    "bench_python_step.py": (["--smoke"], (), False),
    "bench_risk.py": (["--smoke"], ("scipy",), True),
    # one coordinate form (the loop over forms is the same for both): 8 builds and 8 gcc/g++ compiles instead of 16
    "bench_runtime_coefficients.py": (["--smoke", "--forms", "central"], ("jax",), True),
    "bench_sde.py": (["--smoke"], ("scipy", "mpmath"), True),
    "bench_sde_params.py": (["--steps", "20", "--repeat", "1"], ("scipy",), True),
    "bench_startup.py": (["--smoke"], (), False),
    "bench_table_floor.py": (["--cases", "car2", "--trials", "1", "--rounds", "1"], (), True),
    "bench_tangent_cost.py": (["--smoke"], (), True),
    "bench_xla_floor.py": (["--smoke"], ("jax",), False),
    "c_split_experiment.py": (["{tmp}/dubins.c", "8", "{tmp}/split.c"], (), False),
    "central_starts.py": (["--smoke"], (), False),
    "compile_dubins.py": (["--smoke"], (), False),
    "far_constraints.py": (["--smoke"], (), False),
    "far_from_origin.py": (["--smoke"], (), False),
    "hostile_load.py": (["--smoke"], (), False),
    "pickle_system.py": (["car2", "-o", "{tmp}/car2.pkl"], (), False),
    "scale_states.py": (["--smoke"], (), False),
    "stages.py": ([str(ROOT / "specs" / "dubins.yaml"), "python", "c"], (), False),
}


# Scripts run in a fresh interpreter: bench_jax_memory asks for float64 through JAX_ENABLE_X64, which JAX reads
# when it is imported (in this process, before the script sets it).
FRESH_INTERPRETER = {"bench_jax_memory.py"}


def _scripts():
    return sorted(p.name for p in BENCH.glob("*.py") if "__main__" in p.read_text())


def test_every_bench_script_has_a_smoke_entry():
    assert _scripts() == sorted(SMOKE), "give each bench script a tiny-size entry in SMOKE"


def _prepare(name: str, tmp: Path) -> None:
    """What a script reads besides the repository: c_split_experiment splits a generated C file."""
    if name == "c_split_experiment.py":
        from treeringc import build_system, load_spec, render
        for generated in render(build_system(load_spec(str(ROOT / "specs" / "dubins.yaml"))), "c"):
            (tmp / generated.name).write_text(generated.content)


def _jax_x64():
    """JAX's precision switch (None before jax is imported: float32, its default)."""
    return sys.modules["jax"].config.jax_enable_x64 if "jax" in sys.modules else None


@pytest.mark.parametrize("name", sorted(SMOKE))
def test_bench_script_runs_at_a_tiny_size(name, tmp_path, monkeypatch, capsys):
    arguments, packages, needs_gcc = SMOKE[name]
    for package in packages:
        if importlib.util.find_spec(package) is None:
            pytest.skip(f"needs {package} (an extra that CI installs)")
    if needs_gcc and shutil.which("gcc") is None:
        pytest.skip("needs gcc")
    _prepare(name, tmp_path)
    before = set(tmp_path.iterdir())
    argv = [str(BENCH / name)] + [a.replace("{tmp}", str(tmp_path)).replace("{root}", str(ROOT))
                                  for a in arguments]
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    if name in FRESH_INTERPRETER:
        done = subprocess.run([sys.executable, *argv], capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"{name} exited with {done.returncode}\n{done.stderr}"
        assert done.stdout.strip() or set(tmp_path.iterdir()) - before, f"{name} printed and wrote nothing"
        return
    monkeypatch.setattr(sys, "argv", argv)
    monkeypatch.setattr(sys, "path", [str(BENCH)] + sys.path)
    # scripts that load pickled systems raise the recursion limit; the worker's later tests must not inherit
    # it (test_scale_states relies on Python's stack ending at the default limit)
    limit = sys.getrecursionlimit()
    environment = dict(os.environ)
    x64 = _jax_x64()
    try:
        runpy.run_path(str(BENCH / name), run_name="__main__")
    except SystemExit as stop:
        assert stop.code in (None, 0), f"{name} exited with {stop.code!r}"
    finally:
        sys.setrecursionlimit(limit)
        os.environ.clear()
        os.environ.update(environment)
        if "jax" in sys.modules:
            sys.modules["jax"].config.update("jax_enable_x64", bool(x64))
    printed = capsys.readouterr().out
    assert printed.strip() or set(tmp_path.iterdir()) - before, f"{name} printed and wrote nothing"


def test_bench_jax_loads_a_module_with_its_tables_file(tmp_path, monkeypatch):
    """bench_jax.load renders a module into a folder of its own with every file it comes with: a module of
    more than TABLES_FILE_ABOVE bytes of tables (the central order-6 car's numpy module) reads its tables
    file beside it by name, and `--cases car6` stopped at its render (one file expected). Forced here on
    the paper's car with the threshold at 0."""
    from treeringc import build_system, load_spec
    from treeringc.backends.shared import python_table
    monkeypatch.setattr(python_table, "TABLES_FILE_ABOVE", 0)
    monkeypatch.syspath_prepend(str(BENCH))
    import bench_jax
    system = build_system(load_spec(str(ROOT / "specs" / "dubins.yaml")))
    module = bench_jax.load(system, "python", "table", tmp_path)
    assert list(tmp_path.glob("*/*_tables.bin"))
    assert module.propagate(module.initial_moments(), 3).shape == (4, system.n_moments)
