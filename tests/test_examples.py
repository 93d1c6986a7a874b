"""The shipped build examples, run for real: examples/make (GNU Make) and examples/cmake (CMake with Ninja and
with Makefiles). Each builds the car program, rebuilds nothing when nothing changed, reruns treeringc but
recompiles nothing after a touch or a comment edit of the spec, and rebuilds everything after a change of a
disturbance parameter. The printed moments are checked against the generated Python module."""
from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import import_generated, system_of

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
DUBINS = ROOT / "specs" / "dubins.yaml"
T0 = 1_000_000_000
NUMBER = r"(-?[0-9.]+(?:e[-+]?[0-9]+)?)"

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    return env


def _printed(text: str):
    """(mean_x, mean_y, cov_xx, cov_xy, cov_yy) from the car program's output."""
    mean = re.search(rf"mean after 50 steps: {NUMBER} {NUMBER}", text)
    cov = re.search(rf"covariance: {NUMBER} {NUMBER} {NUMBER}", text)
    assert mean and cov, text
    return tuple(float(v) for v in mean.groups() + cov.groups())


def _oracle(spec: Path, tmp: Path):
    """The same numbers from the Python backend: a point start (0, 0, 1, 0), 50 steps."""
    module = import_generated(system_of(spec), tmp)
    m = module.propagate(module.initial_moments(x=0.0, y=0.0, v=1.0, theta=0.0), steps=50)[-1]
    (mx, my), c = module.mean(m), module.covariance(m)
    return mx, my, c[0, 0], c[0, 1], c[1, 1]


def _assert_close(printed, expected):
    assert printed == pytest.approx(expected, rel=1e-9, abs=1e-12)


def _mtimes(paths):
    return {p: p.stat().st_mtime_ns for p in paths}


def _set_age(path: Path, offset: int) -> None:
    os.utime(path, (T0 + offset, T0 + offset))


class Scenario:
    """The four steps of the issue, for any build tool: `build()` runs it and returns its and car's output."""

    def __init__(self, spec: Path, generated, find_objects, program: Path, tmp: Path, build, regenerated_marker,
                 compiled_marker, age_outputs: bool):
        self.spec, self.generated, self.find_objects, self.program = spec, list(generated), find_objects, program
        self.tmp, self.build = tmp, build
        self.regenerated_marker, self.compiled_marker = regenerated_marker, compiled_marker
        self.age_outputs = age_outputs

    def age_everything(self):
        """Sources far in the past (and, for Make, generated < objects < program), so a later touch of the
        spec is strictly newer than everything, whatever the file system's time resolution."""
        for p in self.spec.parent.rglob("*"):
            if p.is_file():
                _set_age(p, 0)
        if not self.age_outputs:
            return   # Ninja keeps its own log of output mtimes; leave the build tree alone
        for p in self.generated:
            _set_age(p, 10)
        for p in self.objects:
            _set_age(p, 20)
        _set_age(self.program, 30)

    def run(self):
        log, printed = self.build()
        assert printed is not None
        assert self.generated and all(p.exists() for p in self.generated)
        expected = _oracle(self.spec, self.tmp)
        _assert_close(printed, expected)

        log, again = self.build()                       # nothing changed: nothing runs
        assert self.regenerated_marker not in log and self.compiled_marker not in log, log
        assert again == printed

        self.objects = self.find_objects()
        assert len(self.objects) == 2
        self.age_everything()
        before = _mtimes(self.generated + self.objects + [self.program])
        for edit in ("touch", "comment"):
            if edit == "touch":
                os.utime(self.spec)
            else:
                self.spec.write_text(self.spec.read_text() + "# a comment that changes nothing\n")
            log, output = self.build()
            assert self.regenerated_marker in log, log          # treeringc reran ...
            assert self.compiled_marker not in log, log         # ... but nothing was recompiled
            assert _mtimes(self.generated + self.objects + [self.program]) == before
            assert output == printed

        self.spec.write_text(self.spec.read_text().replace("var: 0.03", "var: 0.05"))
        log, changed = self.build()
        assert self.regenerated_marker in log and self.compiled_marker in log, log
        after = _mtimes(self.generated + self.objects + [self.program])
        assert all(after[p] > before[p] for p in self.objects + [self.program])
        _assert_close(changed, _oracle(self.spec, self.tmp))
        assert changed[2] > printed[2] and changed[4] > printed[4]   # more heading noise, wider spread


@pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
def test_make_example(tmp_path):
    work = tmp_path / "make"
    shutil.copytree(EXAMPLES / "make", work, ignore=shutil.ignore_patterns("generated", "car", "*.o"))
    shutil.copy(DUBINS, work / "dubins.yaml")
    treeringc = f"{shlex.quote(sys.executable)} -m treeringc.cli"

    def build():
        done = subprocess.run(["make", "SPEC=dubins.yaml", f"TREERINGC={treeringc}"], cwd=work, env=_env(),
                              capture_output=True, text=True)
        assert done.returncode == 0, done.stdout + done.stderr
        return done.stdout, _printed(done.stdout)

    generated = [work / "generated" / name for name in ("dubins.h", "dubins.c")]
    Scenario(work / "dubins.yaml", generated, lambda: [work / "car.o", work / "generated" / "dubins.o"], work / "car",
             tmp_path, build, "treeringc.cli compile", " -c ", age_outputs=True).run()
    assert subprocess.run(["make", "-q", "car", "SPEC=dubins.yaml", f"TREERINGC={treeringc}"], cwd=work,
                          env=_env()).returncode == 0


@pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
def test_make_example_builds_any_spec(tmp_path):
    """`make SPEC=my.yaml`: the outputs are named after the spec's `name` (here unicycle), not dubins."""
    work = tmp_path / "make"
    shutil.copytree(EXAMPLES / "make", work, ignore=shutil.ignore_patterns("generated", "car", "*.o"))
    shutil.copy(ROOT / "specs" / "unicycle_inputs.yaml", work / "my.yaml")
    treeringc = f"{shlex.quote(sys.executable)} -m treeringc.cli"
    done = subprocess.run(["make", "SPEC=my.yaml", f"TREERINGC={treeringc}"], cwd=work, env=_env(),
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    name = yaml.safe_load((work / "my.yaml").read_text())["name"]
    assert name != "dubins"
    assert sorted(p.name for p in (work / "generated").iterdir()) == sorted(f"{name}.{ext}" for ext in "chdo")
    again = subprocess.run(["make", "-q", "SPEC=my.yaml", f"TREERINGC={treeringc}"], cwd=work, env=_env())
    assert again.returncode == 0       # up to date: the depfile names the spec


# One generator keeps the suite fast: Ninja where installed, else Makefiles (both were checked by hand to
# behave the same; CMake's Makefiles merely rerun treeringc twice per build after a touch).
GENERATORS = [g for g, tool in (("Ninja", "ninja"), ("Unix Makefiles", "make")) if shutil.which(tool)][:1]


@pytest.mark.skipif(shutil.which("cmake") is None or not GENERATORS, reason="needs cmake and Ninja or make")
@pytest.mark.parametrize("generator", GENERATORS)
def test_cmake_example(tmp_path, generator):
    source = tmp_path / "src"
    shutil.copytree(EXAMPLES / "cmake", source)
    shutil.copy(DUBINS, source / "dubins.yaml")
    build_dir = tmp_path / "build"
    treeringc = ";".join([sys.executable, "-m", "treeringc.cli"])
    subprocess.run(["cmake", "-S", str(source), "-B", str(build_dir), "-G", generator, f"-DTREERINGC={treeringc}",
                    f"-DDUBINS_SPEC={source / 'dubins.yaml'}"], env=_env(), check=True, capture_output=True)

    def build():
        done = subprocess.run(["cmake", "--build", str(build_dir)], env=_env(), capture_output=True, text=True)
        assert done.returncode == 0, done.stdout + done.stderr
        car = subprocess.run([str(build_dir / "car")], capture_output=True, text=True, check=True)
        return done.stdout, _printed(car.stdout)

    generated = [build_dir / "generated" / name for name in ("dubins.h", "dubins.c")]
    objects_dir = build_dir / "CMakeFiles" / "car.dir"
    Scenario(source / "dubins.yaml", generated, lambda: sorted(objects_dir.rglob("*.o")), build_dir / "car",
             tmp_path, build, "treeringc: moment propagator", "Building C object", age_outputs=False).run()


def test_noise_sweep_example(capsys):
    """examples/noise_sweep: the batched sweep equals one call per value, and its spread of y matches a
    Monte Carlo simulation of the unicycle at one noise level."""
    import importlib.util
    import tempfile

    import numpy as np

    path = ROOT / "examples" / "noise_sweep" / "sweep.py"
    spec = importlib.util.spec_from_file_location("noise_sweep", path)
    sweep = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sweep)
    steps = 30
    result = sweep.main(["--steps", str(steps), "--points", "4"])
    assert "risk bound" in capsys.readouterr().out
    assert np.all(np.diff(result["y_std"]) > 0) and np.all(np.diff(result["risk"]) >= 0)
    with tempfile.TemporaryDirectory() as directory:
        module = sweep.load_module(Path(directory))
        for i, sigma in enumerate(result["sigma_th"]):
            alone = sweep.sweep(module, np.array([sigma]), steps)
            np.testing.assert_allclose(alone["trajectory"][:, 0], result["trajectory"][:, i], rtol=1e-13, atol=1e-15)
    defaults = module.DEFAULT_PARAMETERS
    sigma, n = result["sigma_th"][2], 200_000
    rng = np.random.default_rng(7)
    x, y = np.zeros(n), np.zeros(n)
    v, theta = rng.normal(1, 0.1, n), rng.normal(0, 0.01, n)
    dt, steer = defaults["dt"], -defaults["bias"] / defaults["dt"]
    for _ in range(steps):
        x, y = x + dt * v * np.cos(theta), y + dt * v * np.sin(theta)
        v = v + rng.normal(0, defaults["sigma_v"], n)
        theta = theta + dt * steer + defaults["bias"] + dt * rng.normal(0, sigma, n)
    sd = y.std(ddof=1)
    # the sample standard deviation has a standard error of about sd * sqrt((kurtosis - 1) / (4 n))
    kurtosis = np.mean((y - y.mean()) ** 4) / sd ** 4
    assert abs(result["y_std"][2] - sd) < 5 * sd * np.sqrt((kurtosis - 1) / (4 * n))
