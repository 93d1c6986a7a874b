"""Shared test helpers: compile a spec (a path or YAML text) and import the generated Python module; a child
process that blocks inside TreeRing until a test signals it."""
from __future__ import annotations

import hashlib
import importlib.util
import itertools
import os
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from treeringc import build_system, load_spec, load_spec_text

from treeringc import render
from treeringc.pipeline import Options

ROOT = Path(__file__).resolve().parent.parent
# The environment variable that names the directory c_harness keeps compiled outputs in for this run.
COMPILED_DIRECTORY = "TREERINGC_TEST_COMPILED_DIR"


@pytest.hookimpl(trylast=True)   # after the tmp_path plugin's own configure
def pytest_configure(config):
    """Point JAX's compilation cache at one fresh directory per test run, before any test imports jax.

    XLA's compile of a generated step is most of a JAX test's time, and the same program (the same HLO: the
    same generated source, shapes and dtypes) is compiled by each xdist worker that runs a test of it, and by
    the child interpreters some tests start. JAX keys its cache by the HLO, the compile options and the JAX
    version, so a hit is the executable the test would have compiled. The controller (or the one process)
    makes the directory in pytest's base temporary directory, which pytest rotates like the others; the
    workers and the children inherit the variable. A directory the caller chose is kept."""
    if hasattr(config, "workerinput"):
        return
    if COMPILED_DIRECTORY not in os.environ:   # c_harness's outputs, shared by the workers (see compiled_outputs)
        os.environ[COMPILED_DIRECTORY] = str(config._tmp_path_factory.mktemp("compiled"))
    if "JAX_COMPILATION_CACHE_DIR" in os.environ:
        return
    directory = config._tmp_path_factory.mktemp("jax-compilation-cache")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = str(directory)
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.1")   # not the tiny eager ops
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")
    if "jax" in sys.modules:   # imported already (by a plugin): it has read its environment
        sys.modules["jax"].config.update("jax_compilation_cache_dir", str(directory))


SPECS = sorted((ROOT / "specs").glob("*.yaml"))
_counter = itertools.count()
# The shared helpers compile in raw moments unless the spec or the test chooses: most tests were written
# when raw moments were the default, and say so by not saying. Tests of the compiler's own default (central
# coordinates where available) call build_system directly (tests/test_central.py, tests/test_central_sde.py).
RAW = Options(central=False)


# Each worker builds a system once per (spec, options): build_system is a pure function of the two (frozen
# dataclasses in, a frozen IR out), and many tests read the same system. Errors are not kept (each call raises).
_SYSTEMS: dict = {}


def system_of(spec_or_text, options: Options = Options()):
    """The IR of a spec (a path or YAML text): the options' coordinates, else the spec's, else raw moments."""
    if isinstance(spec_or_text, Path):
        key = (str(spec_or_text), spec_or_text.read_bytes(), options)
    else:
        key = ("test.yaml", spec_or_text.encode(), options)
    if key not in _SYSTEMS:
        _SYSTEMS[key] = _build(spec_or_text, options)
    return _SYSTEMS[key]


def _build(spec_or_text, options: Options):
    if isinstance(spec_or_text, Path):
        spec = load_spec(str(spec_or_text), options.limits)
    else:
        spec = load_spec_text(spec_or_text.encode(), "test.yaml", options.limits)
    if options.central is None and spec.central is None:
        options = replace(options, central=False)
    return build_system(spec, options)


# Each worker imports a generated JAX module once per source text (by its digest): jax.jit keeps what it traced
# and compiled per function object, so a test that imports the source another test imported reuses that
# module's jitted step/propagate (same shapes: no new trace, no new XLA compile). The source is the same bytes,
# so the module is the same artefact the test would have built. Only JAX modules: no test patches them, while
# numpy modules are patched in place by some tests (tests/test_parameters.py, tests/test_monte_carlo.py).
_JAX_MODULES: dict = {}


def import_generated(system, directory: Path, language: str = "python"):
    """Render the Python (or JAX) target of `system` into `directory` and import it under a unique name (a JAX
    source this worker imported before: that module)."""
    (generated,) = render(system, language)
    path = directory / generated.name
    path.write_text(generated.content)
    digest = hashlib.sha256(generated.content.encode()).hexdigest()
    if language == "jax" and digest in _JAX_MODULES:
        return _JAX_MODULES[digest]
    module = _import_file(path, f"generated_{system.name}_{next(_counter)}")
    if language == "jax":
        _JAX_MODULES[digest] = module
    return module


def _import_file(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class Ahead:
    """Things made once each and kept by key: `make(key)` on first use. A module fixture calls `ahead` for
    every key its selected tests need, in their order, so that the builds `make` submits (c_harness.submit)
    compile on both cores while the first tests run; a test then calls the object for its key."""

    def __init__(self, make):
        self.make = make
        self.made = {}

    def ahead(self, key):
        if key not in self.made:
            self.made[key] = self.make(key)
        return self.made[key]

    __call__ = ahead


def selected_params(request):
    """The parameters (fixture or argument name -> value) of each selected test of the requesting module, in
    run order, with the test's name under "test"."""
    for item in request.session.items:
        if getattr(item, "module", None) is request.module:
            callspec = getattr(item, "callspec", None)
            yield dict(callspec.params if callspec else {}, test=item.originalname)


# The modules whose tests compile C or C++, build through make or cmake, or run long Monte Carlo or JAX work:
# marked `slow`, so that `-m "not slow"` gives a subset for an edit loop.
SLOW_MODULES = frozenset(
    {"test_c_backends", "test_c_split", "test_c_table", "test_c_interface", "test_gaussian_c", "test_parameters_c",
     "test_constraints", "test_constraints_central", "test_examples", "test_build_subprocess", "test_names_build",
     "test_monte_carlo", "test_parameters_mc", "test_fuzz", "test_jax_backend", "test_jax_features",
     "test_jax_trajopt", "test_dr_rrt", "test_sde_runtime_expm", "test_central_gaussian", "test_injection"})
# Tests elsewhere that compile C or C++ (by name).
SLOW_NAMES = ("c_family", "c_and_cpp", "in_c_and_cpp", "_c_", "cpp")


# The modules that take the most CPU (measured, heaviest first): run first, so that under xdist
# (`-n auto --dist loadfile`, .ci/run) the last modules a worker takes are short ones and the two workers
# end together. Within a module the order stays the file's; the others keep their order after these.
# CPU-s of each (self + children, summed over its tests; the whole suite 1,694) in a per-test profile of
# e09958e under -n 2: those of 20 CPU-s or more. Two workers taking modules in this order, each module's CPU
# as its time, end 6 s apart (8 s with the nine modules listed before; 0 with every module by cost).
# (suite9 remeasured five of them against 2d0c3f5 at load 5-12: test_c_table 126 -> 99, test_bench_smoke
# 119 and 125 -> 111, test_c_backends 63 -> 55, test_casadi_trajopt 72 -> 33 (the 20-step Hessian at gcc -O0),
# test_runtime_coefficients_c 51 -> 38)
HEAVY_FIRST = ("test_step_data",               # 139
               "test_jax_backend",             # 129
               "test_jax_features",            # 121
               "test_bench_smoke",             # 111
               "test_c_table",                 # 99, most of it compilers
               "test_docs_commands",           # 83
               "test_c_backends",              # 55
               "test_constraints",             # 52
               "test_constraints_central",     # 41
               "test_sde_parameters",          # 39
               "test_risk_bounds",             # 39
               "test_runtime_coefficients_c",  # 38
               "test_casadi_trajopt",          # 33, 17 of them the 20-step disc problem's IPOPT
               "test_closure_smooth",          # 27
               "test_c_block_batch",           # 25
               "test_parameters_c",            # 24
               "test_closure_sde",             # 22
               "test_closure_sde_compose",     # 21
               "test_verify")                  # 20


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    """`-n N` without `--dist`: one module per work unit, heaviest first (`--dist loadfile` in collection order).
    Under xdist's default (`load`) a module's tests are spread over the workers, and each worker builds the
    module's shared artefacts (the C programs its fixtures compile ahead, its JAX modules, its systems) for
    all of them: each C program of tests/test_c_table.py was compiled twice."""
    option = config.option
    if getattr(option, "numprocesses", None) and getattr(option, "dist", None) == "no":
        option.dist = "loadfile"
        option.loadscopereorder = False   # keep HEAVY_FIRST's order (xdist would sort modules by test count)


def _module_name(item) -> str:
    return item.module.__name__ if getattr(item, "module", None) else ""


def pytest_collection_modifyitems(config, items):
    for item in items:
        if _module_name(item) in SLOW_MODULES or any(part in item.originalname for part in SLOW_NAMES):
            item.add_marker(pytest.mark.slow)
    rank = {name: position for position, name in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(_module_name(item), len(HEAVY_FIRST)))   # stable


@pytest.fixture(scope="session", autouse=True)
def compiled_outputs(tmp_path_factory):
    """c_harness keeps what it compiles in this run's directory (pytest removes old ones): the one the
    controller made in pytest_configure, in its base temporary directory, so that the xdist workers share it
    (a program two modules build is compiled once per run, not once per worker that runs one of them);
    c_harness locks each output while it builds it."""
    import c_harness

    shared = os.environ.get(COMPILED_DIRECTORY)
    c_harness.CACHE = Path(shared) if shared and Path(shared).is_dir() else tmp_path_factory.mktemp("compiled")
    yield c_harness.CACHE
    c_harness.shutdown()
    c_harness.CACHE = None


@pytest.fixture
def compile_python(tmp_path):
    def build(spec_or_text, options: Options = Options()):
        return import_generated(system_of(spec_or_text, options), tmp_path)
    return build


# The CLI in a child process, as `python -m treeringc.cli` runs it (argv[1] is taken off first: a spec's name),
# with TreeRing made to block before the fourth moment of that spec: the child prints "blocked" and waits, so a
# test's signal is sure to arrive mid-completion, on a machine of any speed.
BLOCKING_CLI = """
import sys, time
from treeringc.algebra import treering
NAME = sys.argv.pop(1)
def block(system, position):
    if system.spec.name == NAME and position == 3:
        print("blocked", flush=True)
        while True:
            time.sleep(60)
treering.before_each_moment = block
from treeringc import cli
print("ready", flush=True)
sys.exit(cli.run(sys.argv[1:]))
"""


def wait_until_blocked(process) -> None:
    """Read the child's stdout (BLOCKING_CLI) until it says it is blocked inside TreeRing."""
    for line in process.stdout:
        if line.strip() == "blocked":
            break
    assert process.poll() is None, "the compile ended before it could be interrupted"
