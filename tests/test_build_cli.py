"""`treeringc compile` inside builds: quiet atomic writes, --check/--diff, exit codes, depfiles, --list-outputs,
standard input and output, several specs, custom templates. In-process through click's CliRunner."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner

from treeringc.build import batch
from treeringc.cli import main
from treeringc.errors import EXIT_INTERNAL_ERROR, EXIT_INTERRUPTED, EXIT_OK, EXIT_OUT_OF_DATE, EXIT_USER_ERROR

ROOT = Path(__file__).resolve().parent.parent
DUBINS = ROOT / "specs" / "dubins.yaml"
DATA = Path(__file__).resolve().parent / "data" / "build"
UNICYCLE = DATA / "unicycle.yaml"
OLD = 1_000_000_000  # an mtime far in the past, so "not touched" cannot be confused with "rewritten quickly"


def run(*args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input, catch_exceptions=False)


@pytest.fixture(scope="module")
def dubins_py(tmp_path_factory) -> bytes:
    """The Python output of the car, compiled once for the module."""
    out = tmp_path_factory.mktemp("reference")
    assert run("compile", DUBINS, "-o", out).exit_code == 0
    return (out / "dubins.py").read_bytes()


def unsealed(data: bytes) -> bytes:
    """`data` without the digests in its stamp (of the options and of the file itself): what remains must
    be equal when only the stamp's source name, or an option that does not reach this file, differ."""
    return re.sub(rb"(, options [0-9a-f]{16})?, body [0-9a-f]{16}\)", b")", data, count=1)


def snapshot(directory: Path):
    """Every file below `directory` with its bytes, mtime and inode: what 'left as it was' means."""
    return {p.relative_to(directory): (p.read_bytes(), p.stat().st_mtime_ns, p.stat().st_ino)
            for p in sorted(directory.rglob("*")) if p.is_file()}


def age(*paths: Path) -> None:
    for p in paths:
        os.utime(p, (OLD, OLD))


# --- quiet, atomic writes ---------------------------------------------------------------------------------
def test_noop_compile_leaves_the_file_untouched(tmp_path, dubins_py):
    out = tmp_path / "out"
    assert run("compile", DUBINS, "-o", out).exit_code == 0
    target = out / "dubins.py"
    assert target.read_bytes() == dubins_py
    age(target)
    before = snapshot(out)
    result = run("compile", DUBINS, "-o", out)
    assert result.exit_code == 0 and result.stdout == ""
    assert snapshot(out) == before
    assert target.stat().st_mtime == OLD


def test_changed_output_is_replaced_keeping_permissions_and_no_temporaries(tmp_path, dubins_py):
    target = tmp_path / "dubins.py"
    target.write_text("stale\n")
    target.chmod(0o640)
    assert run("compile", DUBINS, "-o", tmp_path).exit_code == 0
    assert target.read_bytes() == dubins_py
    assert target.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dubins.py"]


def test_writes_through_a_symlink_instead_of_replacing_it(tmp_path, dubins_py):
    real = tmp_path / "real"
    real.mkdir()
    (real / "dubins.py").write_text("stale\n")
    (tmp_path / "dubins.py").symlink_to(real / "dubins.py")
    assert run("compile", DUBINS, "-o", tmp_path).exit_code == 0
    assert (tmp_path / "dubins.py").is_symlink()
    assert (real / "dubins.py").read_bytes() == dubins_py


BAD_SPEC = "treeringc: 1\nname: bad\nstates:\n  x: x + y\nmoments: [x]\n"
NO_CLOSURE = (DATA / "blowup.yaml").read_text()


@pytest.mark.parametrize("bad_text, message", [(BAD_SPEC, "bad.yaml:4:"), (NO_CLOSURE, "no finite moment closure")])
def test_a_failing_spec_leaves_every_existing_output_as_it_was(tmp_path, bad_text, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(bad_text)
    out = tmp_path / "out"
    out.mkdir()
    (out / "dubins.py").write_text("stale car\n")        # would be rewritten if the run went ahead
    (out / "bad.py").write_text("old bad\n")
    (out / "both.d").write_text("old depfile\n")
    age(*out.iterdir())
    before = snapshot(out)
    result = run("compile", DUBINS, bad, "-o", out, "--depfile", out / "both.d", "--max-degree", "16")
    assert result.exit_code == EXIT_USER_ERROR
    assert message in result.stderr and "Traceback" not in result.stderr
    assert snapshot(out) == before


def test_every_failing_spec_is_reported_in_one_run(tmp_path):
    for name in ("one", "two"):
        (tmp_path / f"{name}.yaml").write_text(BAD_SPEC.replace("name: bad", f"name: {name}"))
    result = run("compile", tmp_path / "one.yaml", tmp_path / "two.yaml", "-o", tmp_path)
    assert result.exit_code == EXIT_USER_ERROR
    assert "one.yaml:4:" in result.stderr and "two.yaml:4:" in result.stderr


def test_an_output_may_not_overwrite_the_spec(tmp_path):
    spec = tmp_path / "dubins.py"   # a spec that happens to be named like its output
    shutil.copy(DUBINS, spec)
    result = run("compile", spec, "-o", tmp_path)
    assert result.exit_code == EXIT_USER_ERROR and "input of this run" in result.stderr
    assert spec.read_bytes() == DUBINS.read_bytes()


# --- --check / --diff and exit codes ----------------------------------------------------------------------
def test_check_passes_when_up_to_date_and_writes_nothing(tmp_path):
    assert run("compile", DUBINS, "-o", tmp_path).exit_code == 0
    age(tmp_path / "dubins.py")
    before = snapshot(tmp_path)
    result = run("compile", DUBINS, "-o", tmp_path, "--check")
    assert result.exit_code == EXIT_OK and result.stdout == ""
    assert snapshot(tmp_path) == before


def test_check_fails_naming_stale_and_missing_outputs(tmp_path):
    (tmp_path / "dubins.py").write_text("stale\n")
    before = snapshot(tmp_path)
    result = run("compile", DUBINS, UNICYCLE, "-o", tmp_path, "--check")
    assert result.exit_code == EXIT_OUT_OF_DATE
    assert f"out of date: {tmp_path / 'dubins.py'}" in result.stderr
    assert f"missing: {tmp_path / 'unicycle.py'}" in result.stderr
    assert snapshot(tmp_path) == before


def test_diff_prints_a_unified_diff_and_fails(tmp_path, dubins_py):
    lines = dubins_py.decode().splitlines(keepends=True)
    edited = lines[:10] + ["# a hand edit\n"] + lines[10:]
    (tmp_path / "dubins.py").write_text("".join(edited))
    result = run("compile", DUBINS, "-o", tmp_path, "--diff")
    assert result.exit_code == EXIT_OUT_OF_DATE
    name = tmp_path / "dubins.py"
    assert result.stdout.startswith(f"--- a/{name}\n+++ b/{name}\n@@ -8,7 +8,6 @@\n")
    assert "\n-# a hand edit\n" in result.stdout
    assert sum(line.startswith(("-", "+")) for line in result.stdout.splitlines()) == 3  # ---, +++, one line
    assert (tmp_path / "dubins.py").read_text() == "".join(edited)


def test_usage_errors_exit_with_2(tmp_path):
    assert run("compile", DUBINS, "--no-such-option").exit_code == EXIT_USER_ERROR
    assert run("compile", "-o", tmp_path).exit_code == EXIT_USER_ERROR                     # no SPEC
    assert run("compile", DUBINS, UNICYCLE, "-o", "-").exit_code == EXIT_USER_ERROR        # two specs to stdout
    assert run("compile", "-", "-", "-o", tmp_path, input="").exit_code == EXIT_USER_ERROR
    assert run("compile", DUBINS, "-o", "-", "--check").exit_code == EXIT_USER_ERROR
    assert run("compile", DUBINS, UNICYCLE, "-o", tmp_path / "one.py").exit_code == EXIT_USER_ERROR
    assert run("compile", tmp_path / "missing.yaml", "-o", tmp_path).exit_code == EXIT_USER_ERROR
    assert list(tmp_path.iterdir()) == []


def _raise(exception):
    def fail(*args, **kwargs):
        raise exception
    return fail


def test_internal_error_is_one_line_asking_for_a_report(tmp_path, monkeypatch):
    monkeypatch.setattr(batch, "build_system", _raise(RuntimeError("boom")))
    result = run("compile", DUBINS, "-o", tmp_path)
    assert result.exit_code == EXIT_INTERNAL_ERROR
    assert result.stderr.count("\n") == 1 and "please report" in result.stderr and "boom" in result.stderr
    debug = CliRunner().invoke(main, ["--debug", "compile", str(DUBINS), "-o", str(tmp_path)])
    assert debug.exit_code == EXIT_INTERNAL_ERROR and "Traceback" in debug.stderr
    assert list(tmp_path.iterdir()) == []


def test_keyboard_interrupt_exits_130(tmp_path, monkeypatch):
    monkeypatch.setattr(batch, "build_system", _raise(KeyboardInterrupt()))
    result = run("compile", DUBINS, "-o", tmp_path)
    assert result.exit_code == EXIT_INTERRUPTED and "no output was changed" in result.stderr


# --- depfiles and --list-outputs ----------------------------------------------------------------------------
def test_depfile_escapes_space_hash_and_colon(tmp_path):
    spec_dir = tmp_path / "my specs"
    spec_dir.mkdir()
    shutil.copy(DUBINS, spec_dir / "car #1.yaml")
    out = tmp_path / "gen#1:x"
    result = run("compile", spec_dir / "car #1.yaml", "-o", out, "--depfile", tmp_path / "car.d")
    assert result.exit_code == 0
    expected = (f"{tmp_path}/gen\\#1\\:x/dubins.py: \\\n"
                f"  {tmp_path}/my\\ specs/car\\ \\#1.yaml\n")
    assert (tmp_path / "car.d").read_text() == expected


def _make_question(directory: Path) -> int:
    """`make -q`: 0 when the target is up to date, 1 when it would be rebuilt."""
    return subprocess.run(["make", "-q", "-C", str(directory)], capture_output=True).returncode


@pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
def test_make_reads_the_escaped_depfile(tmp_path, monkeypatch):
    """The oracle for escaping is Make itself: it must find the odd spec name and see it change."""
    monkeypatch.chdir(tmp_path)
    spec = tmp_path / "car 1#x:y.yaml"
    shutil.copy(DUBINS, spec)
    assert run("compile", spec.name, "-o", "out dir", "--depfile", "car.d").exit_code == 0
    assert (tmp_path / "car.d").read_text() == "out\\ dir/dubins.py: \\\n  car\\ 1\\#x\\:y.yaml\n"
    (tmp_path / "Makefile").write_text("all: out\\ dir/dubins.py\nout\\ dir/dubins.py:\n\ttouch '$@'\n"
                                       "include car.d\n")
    age(spec)
    assert _make_question(tmp_path) == 0
    os.utime(spec)   # now newer than the output
    assert _make_question(tmp_path) == 1


def test_depfile_lists_the_template_directory_and_its_files(tmp_path):
    templates = tmp_path / "tpl"
    (templates / "python").mkdir(parents=True)
    (templates / "python" / "module.py.jinja").write_text("# custom module {{ system.name }}\n")
    (templates / "python" / ".module.py.jinja.swp").write_text("editor junk")
    out = tmp_path / "out"
    result = run("compile", DUBINS, "-o", out, "--templates", templates, "--depfile", out / "dubins.d")
    assert result.exit_code == 0
    assert (out / "dubins.py").read_text() == "# custom module dubins\n"
    template_file = f"{templates}/python/module.py.jinja"
    assert (out / "dubins.d").read_text() == (
        f"{out}/dubins.py: \\\n  {DUBINS} \\\n  {templates} \\\n  {template_file}\n\n{template_file}:\n")


def test_depfile_is_written_quietly_too(tmp_path):
    args = ("compile", DUBINS, "-o", tmp_path, "--depfile", tmp_path / "dubins.d")
    assert run(*args).exit_code == 0
    age(tmp_path / "dubins.d", tmp_path / "dubins.py")
    before = snapshot(tmp_path)
    assert run(*args).exit_code == 0
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("language, specs, output, n_files", [
    ("python", (DUBINS,), "out", 1), ("python", (DUBINS,), "out/car.py", 1), ("python", (DUBINS, UNICYCLE), "out", 2),
    ("python", (DUBINS, UNICYCLE), ".", 2), ("c", (DUBINS, UNICYCLE), "out", 4), ("cpp", (DUBINS,), "car.hpp", 1),
    ("jax", (DUBINS, UNICYCLE), "gen", 2), ("jax", (DUBINS,), "gen/dubins_jax.py", 1)])
def test_list_outputs_is_what_compile_writes(tmp_path, monkeypatch, language, specs, output, n_files):
    monkeypatch.chdir(tmp_path)
    listed = run("compile", *specs, "--lang", language, "-o", output, "--list-outputs")
    assert listed.exit_code == 0
    assert sorted(p for p in tmp_path.rglob("*")) == []          # listing wrote nothing
    assert run("compile", *specs, "--lang", language, "-o", output).exit_code == 0
    written = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert sorted(listed.stdout.splitlines()) == written
    assert len(written) == n_files


def test_depfile_of_several_specs_has_a_rule_each(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(DUBINS, "car.yaml")
    shutil.copy(UNICYCLE, "uni.yaml")
    assert run("compile", "car.yaml", "uni.yaml", "--lang", "c", "-o", "gen", "--depfile", "all.d").exit_code == 0
    assert Path("all.d").read_text() == ("gen/dubins.h gen/dubins.c: \\\n  car.yaml\n"
                                         "gen/unicycle.h gen/unicycle.c: \\\n  uni.yaml\n")


def test_depfile_target_replaces_the_outputs_as_target(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(DUBINS, "car.yaml")
    result = run("compile", "car.yaml", "--lang", "c", "-o", "gen", "--depfile", "car.d", "--depfile-target", "gen/dubins.h")
    assert result.exit_code == 0
    assert Path("car.d").read_text() == "gen/dubins.h: \\\n  car.yaml\n"
    assert run("compile", "car.yaml", "--depfile-target", "x").exit_code == EXIT_USER_ERROR  # needs --depfile


# --- streams, several specs, templates -----------------------------------------------------------------------
def test_spec_from_stdin(tmp_path, dubins_py):
    result = run("compile", "-", "-o", tmp_path, input=DUBINS.read_bytes())
    assert result.exit_code == 0
    # Only the stamp names the source: a file's base name, or <stdin>.
    assert unsealed((tmp_path / "dubins.py").read_bytes()) == unsealed(
        dubins_py.replace(b"from dubins.yaml", b"from <stdin>", 1))


def test_output_to_stdout_writes_no_file(tmp_path, monkeypatch, dubins_py):
    monkeypatch.chdir(tmp_path)
    result = run("compile", DUBINS, "-o", "-")
    assert result.exit_code == 0
    assert result.stdout_bytes == dubins_py
    assert list(tmp_path.iterdir()) == []


def test_single_file_targets_go_to_stdout_but_c_is_two_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = run("compile", DUBINS, "--lang", "cpp", "-o", "-")
    assert result.exit_code == 0
    assert run("compile", DUBINS, "--lang", "cpp", "-o", "car.hpp").exit_code == 0
    assert result.stdout_bytes == Path("car.hpp").read_bytes()
    c = run("compile", DUBINS, "--lang", "c", "-o", "-")
    assert c.exit_code == EXIT_USER_ERROR and "more than one file" in c.stderr and c.stdout == ""


def test_jax_target_writes_one_module_with_depfile_stdout_and_check(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(DUBINS, "car.yaml")
    assert run("compile", "car.yaml", "--lang", "jax", "-o", "gen", "--depfile", "gen/car.d").exit_code == 0
    assert sorted(p.name for p in Path("gen").iterdir()) == ["car.d", "dubins_jax.py"]
    assert Path("gen/car.d").read_text() == "gen/dubins_jax.py: \\\n  car.yaml\n"
    module = Path("gen/dubins_jax.py").read_text()
    assert "import jax.numpy as jnp" in module and "import numpy" not in module
    assert run("compile", "car.yaml", "--lang", "jax", "-o", "-").stdout == module
    assert run("compile", "car.yaml", "--lang", "jax", "-o", "gen", "--check").exit_code == 0
    # the numpy module is dubins.py, beside it: compiling both into one folder keeps both
    assert run("compile", "car.yaml", "--lang", "python", "-o", "gen").exit_code == 0
    assert sorted(p.name for p in Path("gen").iterdir()) == ["car.d", "dubins.py", "dubins_jax.py"]
    assert "import numpy as np" in Path("gen/dubins.py").read_text()
    assert run("compile", "car.yaml", "--lang", "jax", "-o", "gen", "--check").exit_code == 0
    # one file named by -o for both targets: neither target's up-to-date check accepts the other's file
    assert run("compile", "car.yaml", "--lang", "python", "-o", "gen/dubins_jax.py", "--check").exit_code == 1
    assert run("compile", "car.yaml", "--lang", "jax", "-o", "gen/dubins.py", "--check").exit_code == 1


@pytest.mark.parametrize("shell, marker", [("bash", "complete -o"), ("zsh", "#compdef treeringc"),
                                           ("fish", "complete --no-files --command treeringc")])
def test_shell_completion_scripts(shell, marker):
    result = CliRunner().invoke(main, [], prog_name="treeringc", env={"_TREERINGC_COMPLETE": f"{shell}_source"})
    assert result.exit_code == 0 and marker in result.stdout


def test_shell_completion_completes_options():
    env = {"_TREERINGC_COMPLETE": "bash_complete", "COMP_WORDS": "treeringc compile --list", "COMP_CWORD": "2"}
    result = CliRunner().invoke(main, [], prog_name="treeringc", env=env)
    assert result.stdout.splitlines() == ["plain,--list-outputs"]


def test_several_specs_equal_separate_compiles(tmp_path):
    assert run("compile", DUBINS, UNICYCLE, "-o", tmp_path / "both").exit_code == 0
    for spec, name in ((DUBINS, "dubins.py"), (UNICYCLE, "unicycle.py")):
        assert run("compile", spec, "-o", tmp_path / name).exit_code == 0
        assert (tmp_path / "both" / name).read_bytes() == (tmp_path / name).read_bytes()


def test_comment_edits_do_not_change_the_output_but_parameters_do(tmp_path, dubins_py):
    text = DUBINS.read_text()
    (tmp_path / "comment.yaml").write_text("# an extra comment line\n" + text.replace("name: dubins", "name: dubins  # eol"))
    (tmp_path / "param.yaml").write_text(text.replace("var: 0.03", "var: 0.05"))
    for name in ("comment", "param"):
        assert run("compile", tmp_path / f"{name}.yaml", "-o", tmp_path / f"{name}.py").exit_code == 0
    normalise = lambda data: unsealed(data.replace(b"from comment.yaml", b"from dubins.yaml"))  # noqa: E731
    assert normalise((tmp_path / "comment.py").read_bytes()) == unsealed(dubins_py)
    assert (tmp_path / "param.py").read_bytes() != dubins_py


def test_templates_override_only_the_templates_given(tmp_path):
    """A C header override keeps the built-in source; an undefined variable is a user error, nothing written."""
    templates = tmp_path / "tpl"
    (templates / "c").mkdir(parents=True)
    (templates / "c" / "header.h.jinja").write_text("/* {{ stamp|c_comment }} */\n/* team header of {{ prefix }} */\n")
    reference, custom = tmp_path / "builtin", tmp_path / "custom"
    assert run("compile", DUBINS, "--lang", "c", "-o", reference).exit_code == 0
    assert run("compile", DUBINS, "--lang", "c", "-o", custom, "--templates", templates).exit_code == 0
    assert (custom / "dubins.h").read_text().endswith("/* team header of dubins */\n")
    assert unsealed((custom / "dubins.c").read_bytes()) == unsealed((reference / "dubins.c").read_bytes())
    assert b", options " in (custom / "dubins.c").read_bytes()[:300]      # the stamp names the templates used
    (templates / "c" / "header.h.jinja").write_text("{{ no_such_variable }}\n")
    broken = run("compile", DUBINS, "--lang", "c", "-o", tmp_path / "broken", "--templates", templates)
    assert broken.exit_code == EXIT_USER_ERROR and "template error" in broken.stderr
    assert not (tmp_path / "broken").exists()


def test_make_escape_follows_gcc():
    from treeringc.build.buildmeta import make_escape
    from treeringc.errors import OutputError
    assert make_escape("a b#d:e") == "a\\ b\\#d\\:e"
    assert make_escape("dir\\ x") == "dir\\\\\\ x"        # backslashes before a space double, then escape it
    for refused in ("x\\", "a\nb", "a$b", "a;b"):          # tests/test_depfile_make.py has them all, against make
        with pytest.raises(OutputError):
            make_escape(refused)
