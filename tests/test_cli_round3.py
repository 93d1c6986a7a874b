"""Issue 30 at the command line: the one line a successful `treeringc compile` prints (unless -q), options that
would do nothing, user text that reaches the terminal, templates that are not files."""
import re
from pathlib import Path

from click.testing import CliRunner

from treeringc.cli import main

ROOT = Path(__file__).resolve().parent.parent
DUBINS = ROOT / "specs" / "dubins.yaml"


def compile_(*args):
    return CliRunner().invoke(main, ["compile", *map(str, args)], catch_exceptions=False)


def test_a_compile_says_what_it_wrote_and_the_basis(tmp_path):
    result = compile_(DUBINS, "--lang", "c", "-o", tmp_path)
    assert result.exit_code == 0 and result.stdout == ""
    (line,) = result.stderr.splitlines()
    assert re.fullmatch(rf"treeringc: wrote {tmp_path}/dubins\.h, {tmp_path}/dubins\.c "
                        r"\(dubins: 22 moments, central, reduced\) in [0-9]+\.[0-9]{2} s", line), line


def test_an_up_to_date_compile_says_so_and_quiet_says_nothing(tmp_path):
    assert compile_(DUBINS, "-o", tmp_path).exit_code == 0
    again = compile_(DUBINS, "-o", tmp_path)
    assert again.exit_code == 0 and again.stderr == f"treeringc: up to date: {tmp_path}/dubins.py\n"
    forced = compile_(DUBINS, "-o", tmp_path, "--force")
    assert "nothing to write (dubins: 22 moments, central" in forced.stderr
    assert compile_(DUBINS, "-o", tmp_path, "--force", "-q").stderr == ""
    assert compile_(DUBINS, "-o", tmp_path, "-q").stderr == ""


def test_precision_float_is_refused_where_it_would_do_nothing(tmp_path):
    for language, hint in (("cpp", "NAME::step<float>"), ("python", "float64"), ("jax", "jax_enable_x64")):
        result = compile_(DUBINS, "--lang", language, "--precision", "float", "-o", tmp_path)
        assert result.exit_code == 2 and "--precision applies to --lang c only" in result.stderr, result.stderr
        assert hint in result.stderr
    assert list(tmp_path.iterdir()) == []
    assert compile_(DUBINS, "--lang", "c", "--precision", "float", "-o", tmp_path).exit_code == 0


def test_a_file_name_with_an_escape_sequence_reaches_the_terminal_escaped(tmp_path, monkeypatch):
    """An OSC sequence (set the terminal title) in a spec's file name, in an error message."""
    monkeypatch.chdir(tmp_path)
    name = "bad\x1b]0;owned\x07.yaml"
    Path(name).write_text("treeringc: 1\nname: demo\nstates: {x: x + y}\nmoments: [x]\n")
    result = compile_(name, "-o", "out")
    assert result.exit_code == 2
    assert "\x1b" not in result.stderr and "\x07" not in result.stderr
    assert result.stderr.startswith("bad\\u001b]0;owned\\u0007.yaml:3:"), result.stderr


def test_a_custom_template_that_is_a_device_is_a_template_error(tmp_path):
    templates = tmp_path / "templates" / "python"
    templates.mkdir(parents=True)
    (templates / "module.py.jinja").symlink_to("/dev/zero")
    result = compile_(DUBINS, "--templates", tmp_path / "templates", "-o", tmp_path / "out")
    assert result.exit_code == 2, result.stderr
    assert result.stderr == f"{templates}/module.py.jinja:1:1: error: template error: not a regular file\n"
    assert not (tmp_path / "out").exists()
