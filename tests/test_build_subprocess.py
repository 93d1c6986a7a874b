"""What needs real processes: byte-identical output across hash seeds and working directories, and a real
SIGINT in the middle of a long compile (TreeRing made to block there, conftest.BLOCKING_CLI)."""
from __future__ import annotations

import importlib.util
import os
import shutil
import signal
import subprocess
import sys

import pytest
from pathlib import Path

from conftest import BLOCKING_CLI, wait_until_blocked

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data" / "build"
SPECS = (ROOT / "specs" / "dubins.yaml", DATA / "unicycle.yaml")
LANGUAGES = tuple(lang for lang in ("python", "c", "cpp", "jax")
                  if importlib.util.find_spec(f"treeringc.backends.{lang}") is not None)

# Build every spec in both forms and render it in every available language, inside one interpreter (the
# pipeline's output is what must not vary; the CLI writes those bytes unchanged, see test_build_cli.py).
DRIVER = f"""
import pathlib, sys
from treeringc import Options, build_system, load_spec
from treeringc import render
out, specs = pathlib.Path(sys.argv[1]), sys.argv[2:]
for form in ("reduced", "unreduced"):
    for path in specs:
        system = build_system(load_spec(path), Options(form=form))
        for lang in {LANGUAGES!r}:
            for generated in render(system, lang):
                target = out / (lang + "-" + form) / generated.name
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(generated.content.encode("utf-8"))
"""


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    env.update(extra)
    return env


def _files(directory: Path):
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


def test_output_is_byte_identical_across_hash_seeds_and_working_directories(tmp_path):
    here = tmp_path / "a"
    (here / "specs").mkdir(parents=True)
    for spec in SPECS:
        shutil.copy(spec, here / "specs" / spec.name)
    elsewhere = tmp_path / "b" / "deeper"
    elsewhere.mkdir(parents=True)
    processes = {}
    for seed in ("0", "1", "2718281"):
        for cwd, spec_args in ((here, [f"specs/{s.name}" for s in SPECS]),
                               (elsewhere, [str(here / "specs" / s.name) for s in SPECS])):
            out = tmp_path / f"out-{seed}-{cwd.name}"
            processes[(seed, cwd.name)] = (out, subprocess.Popen(
                [sys.executable, "-c", DRIVER, str(out), *spec_args], cwd=cwd, env=_env(PYTHONHASHSEED=seed)))
    runs = {}
    for key, (out, process) in processes.items():
        assert process.wait(timeout=300) == 0
        runs[key] = _files(out)
    reference = next(iter(runs.values()))
    assert len(reference) == len(SPECS) * 2 * sum({"c": 2}.get(lang, 1) for lang in LANGUAGES)
    for key, files in runs.items():
        assert files == reference, f"output differs for PYTHONHASHSEED, cwd = {key}"
    for content in reference.values():
        assert str(tmp_path).encode() not in content   # no absolute path leaks into generated code


def test_sigint_mid_compile_leaves_every_output_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    for name in ("dubins.py", "blowup.py", "build.d"):
        (out / name).write_text(f"previous {name}\n")
        os.utime(out / name, (1_000_000_000, 1_000_000_000))
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns, p.stat().st_ino) for p in out.iterdir()}
    # x' = x^2 + w has no finite closure: with huge budgets TreeRing keeps working until interrupted.
    process = subprocess.Popen(
        [sys.executable, "-c", BLOCKING_CLI, "blowup", "compile", str(SPECS[0]), str(DATA / "blowup.yaml"), "-o",
         str(out), "--depfile", str(out / "build.d"), "--max-degree", "1000000", "--max-moments", "1000000",
         "--max-seconds", "120"], env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until_blocked(process)   # the car is done; the blow-up is deep in TreeRing
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130, stderr
    assert "interrupted; no output was changed" in stderr and "Traceback" not in stderr
    after = {p.name: (p.read_bytes(), p.stat().st_mtime_ns, p.stat().st_ino) for p in out.iterdir()}
    assert after == before


TREERINGC = Path(sys.executable).with_name("treeringc")


def _signal_when_blocked(signum: int, args, **popen):
    process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)
    try:
        wait_until_blocked(process)
        process.send_signal(signum)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return process.returncode, stderr


# The console script's main, run with an import hook that sends SIGINT to the process the moment a given
# module starts importing: a Ctrl-C at exactly that point, on a machine of any speed.
INTERRUPTING_LAUNCHER = """
import os, signal, sys
MODULE = sys.argv[1]
class Interrupt:
    def find_spec(self, name, path=None, target=None):
        if name == MODULE:
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)
        return None
sys.meta_path.insert(0, Interrupt())
from treeringc._entry import main
sys.argv = ["treeringc"] + sys.argv[2:]
main()
"""


@pytest.mark.parametrize("module", ["treeringc.errors", "treeringc.cli", "click", "yaml", "sympy", "jinja2"])
def test_ctrl_c_while_importing_gives_the_message_and_130(tmp_path, module):
    """Ctrl-C while any module loads, from treeringc's first import to SymPy's (most of a second)."""
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-c", INTERRUPTING_LAUNCHER, module, "compile", str(SPECS[0]),
                             "-o", str(out)], env=_env(), capture_output=True, text=True, timeout=120)
    assert result.returncode == 130, result.stderr
    assert result.stderr == "treeringc: interrupted; no output was changed\n"
    assert not out.exists()


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_mid_compile_are_handled_like_ctrl_c(tmp_path, signum):
    out = tmp_path / "out"
    out.mkdir()
    (out / "dubins.py").write_text("previous\n")
    code, stderr = _signal_when_blocked(signum, [
        sys.executable, "-c", BLOCKING_CLI, "blowup", "compile", str(SPECS[0]), str(DATA / "blowup.yaml"), "-o",
        str(out), "--max-degree", "1000000", "--max-moments", "1000000", "--max-seconds", "120"], env=_env())
    assert code == 128 + signum, stderr
    assert f"terminated by {signal.Signals(signum).name}; no output was changed" in stderr
    assert "Traceback" not in stderr
    assert sorted(p.name for p in out.iterdir()) == ["dubins.py"] and (out / "dubins.py").read_text() == "previous\n"
