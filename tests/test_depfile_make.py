"""Depfiles against real GNU Make, over arbitrary file names: whatever a path holds, the depfile either names
it so that Make runs no recipe of its own making and honours the dependency (rebuilds the target exactly when
the prerequisite is newer, seeing exactly the path as `$@`), or treeringc refuses it with a reason."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ROOT
from treeringc.build.buildmeta import _MAKE_REFUSED, Rule, depfile_text, make_escape
from treeringc.cli import main
from treeringc.errors import OutputError

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
EXAMPLES = int(os.environ.get("TREERINGC_FUZZ_EXAMPLES", "60"))

# Every printable ASCII character, whitespace and a few non-ASCII and non-UTF-8 ones; no '/' or NUL, which
# no file name component holds.
_ALPHABET = [chr(c) for c in range(0x20, 0x7F) if chr(c) != "/"] + ["\t", "\n", "\r", "\x1b", "é", "\u2028",
                                                                   os.fsdecode(b"\xff")]
names = st.text(alphabet=st.sampled_from(_ALPHABET), min_size=1, max_size=12).filter(lambda n: n not in (".", ".."))
# The shell make hands recipes to: it only records the command it was asked to run.
RECORDER = "#!/bin/sh\nprintf '%s\\n' \"$2\" >> \"$RECORD\"\n"


def _refusable(name: str) -> bool:
    return (any(ch in _MAKE_REFUSED or ord(ch) < 0x20 or ord(ch) == 0x7F for ch in name) or name.endswith(("&", "\\", " "))
            or (name.startswith(".") and name[1:].replace("_", "").isupper() and name[1:].isupper()))


def _make(directory: Path) -> list:
    record = directory / "record"
    record.unlink(missing_ok=True)
    result = subprocess.run(["make", "-s", "-f", "rules.mk", f"SHELL={directory / 'recorder'}"], cwd=directory,
                            capture_output=True, env={**os.environ, "RECORD": str(record)})
    assert result.returncode == 0, result.stderr
    return record.read_bytes().decode("utf-8", "surrogateescape").split("\n")[:-1] if record.exists() else []


def _check_with_make(directory: Path, target: str, prerequisite: str) -> None:
    directory.mkdir()
    (directory / "recorder").write_text(RECORDER)
    (directory / "recorder").chmod(0o755)
    # a match-anything rule gives the target a recipe that only shows which target make rebuilds
    (directory / "rules.mk").write_text("include dep.d\n%:: ; : $@\n")
    # the target sits in a directory: make never picks a name starting with '.' as its default goal
    target = f"out/{target}"
    (directory / "out").mkdir()
    (directory / "dep.d").write_bytes(depfile_text([Rule((target,), (prerequisite,))]).encode("utf-8", "surrogateescape"))
    target_path, prerequisite_path = directory / target, directory / prerequisite
    target_path.write_text("target")
    prerequisite_path.write_text("prerequisite")
    os.utime(target_path, (1_000_000, 1_000_000))
    os.utime(prerequisite_path, (2_000_000, 2_000_000))
    assert _make(directory) == [f": {target}"]       # stale: rebuilt, and nothing else runs
    os.utime(target_path, (3_000_000, 3_000_000))
    assert _make(directory) == []                    # up to date: nothing runs


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                      HealthCheck.function_scoped_fixture],
          database=None)
@given(target=names, prerequisite=names)
def test_make_honours_every_name_the_depfile_accepts(tmp_path_factory, target, prerequisite):
    if target == prerequisite:
        return
    try:
        make_escape(target), make_escape(prerequisite)
    except OutputError:
        assert _refusable(target) or _refusable(prerequisite)
        return
    assert not _refusable(target) and not _refusable(prerequisite)
    _check_with_make(tmp_path_factory.mktemp("make") / "d", target, prerequisite)


TABLE = ["a b", "a#b", "a:b", "a\\b", "a\\ b", "a\\#b", "~user", "a'b", 'a"b', "a!b", "a,b",
         "a{b}", "-a", "a)b"[:1] + "b", "é", os.fsdecode(b"caf\xe9"), "a&b", ".hidden", "a\u2028b", "tab-free"]


@pytest.mark.parametrize("name", TABLE)
def test_make_honours_odd_names(tmp_path, name):
    _check_with_make(tmp_path / "d", name, "spec.yaml")
    _check_with_make(tmp_path / "e", "out.py", name)


@pytest.mark.parametrize("name", ["a;b", "Makefile;touch${IFS}PWNED;", "a=b", "a%b", "a|b", "lib(member)", "a*b",
                                  "a?b", "a[b]", "a$b", "a`b`", "a\nb", "a\tb", ".PHONY", ".SECONDEXPANSION",
                                  "grouped&", "x\\", "x\\\\", "space "])
def test_names_make_cannot_read_literally_are_refused(name):
    with pytest.raises(OutputError, match="a depfile cannot name"):
        make_escape(name)


def test_the_red_team_spec_name_is_refused_and_nothing_is_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    name = "Makefile;touch${IFS}PWNED;.yaml"
    shutil.copy(ROOT / "specs" / "dubins.yaml", name)
    result = CliRunner().invoke(main, ["compile", name, "-o", "gen", "--depfile", "gen/dubins.d"])
    assert result.exit_code == 2
    assert "';' would start a recipe that Make runs" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_check_and_diff_report_a_missing_or_stale_depfile(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(ROOT / "specs" / "dubins.yaml", "car.yaml")
    args = ["compile", "car.yaml", "-o", "gen", "--depfile", "gen/car.d"]
    runner = CliRunner()
    assert runner.invoke(main, args).exit_code == 0
    assert runner.invoke(main, args + ["--check"]).exit_code == 0
    os.unlink("gen/car.d")
    missing = runner.invoke(main, args + ["--check"])
    assert missing.exit_code == 1 and "missing: gen/car.d" in missing.stderr
    Path("gen/car.d").write_text("stale: rule\n")
    stale = runner.invoke(main, args + ["--diff"])
    assert stale.exit_code == 1 and "out of date: gen/car.d" in stale.stderr and "-stale: rule" in stale.stdout
    assert Path("gen/car.d").read_text() == "stale: rule\n"     # --check and --diff write nothing
