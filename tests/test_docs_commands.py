"""Every fenced block of the documentation is true (issue 30): README.md, docs/*.md and examples/*/README.md.

- Shell blocks (```sh): every command is run here, or mapped in MAPPED to the test that runs it, or is a
  `pip install`/`pip wheel` whose form is checked against pyproject.toml (the path is `.` or a built wheel,
  every extra it names exists). treeringc commands run in process, in a temporary copy of the files they read
  (the blocks of one page in order, as a reader would type them), and must exit 0 (`--check`/`--diff`: 0 or 1,
  up to date or stale); `python -c` runs; the example scripts run with small sizes appended (EXAMPLE_SIZES);
  bench scripts must have a smoke entry (tests/test_bench_smoke.py) and take the options the docs give them.
  A command that is none of these fails `test_every_shell_command_is_run_or_mapped`.
- Python blocks are examples of generated modules: each is run in a fresh interpreter after compiling the
  specs it imports (PYTHON_BLOCKS) into a temporary directory; a new block without an entry fails.
- C and C++ blocks compile with gcc -std=c99 (g++ -std=c++17) -Wall -Wextra -Werror -pedantic beside the
  generated files of their spec (C_BLOCKS); excerpts of a header are compiled after the real header, so that
  they cannot drift from it.
- YAML blocks parse; complete specs compile; a pre-commit configuration's hooks run.
- Unlabelled and `text` blocks are output: none may look like a command (label it `sh`).
Behaviour is checked, not generated text (the default coordinates may change)."""
from __future__ import annotations

import glob
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from conftest import ROOT
from test_bench_smoke import SMOKE
from treeringc import Options, load_spec, load_spec_text, pipeline, render
from treeringc.build import batch
from treeringc.cli import main
from treeringc.options import Budget

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "examples").glob("*/README.md"))]
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.M | re.S)
EXTRAS = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"])
OUTPUT_LANGUAGES = {"", "text"}
DATA_LANGUAGES = {"yaml", "json", "make", "cmake"}
LANGUAGES = {"sh", "python", "c", "c++"} | OUTPUT_LANGUAGES | DATA_LANGUAGES
LOOKS_LIKE_A_COMMAND = re.compile(r"^\s*(\$ |pip |python3? |PYTHONPATH=|treeringc (compile|basis|verify|schema) "
                                  r"(?!.*\[))", re.M)

# Commands run by another test (a prefix of the command, after leading VAR=value assignments).
MAPPED = {
    "python -m pytest": "the test suite itself (.ci/run runs it; tests/test_readme.py checks the README's form)",
    "python examples/jax_trajopt/trajopt.py": "tests/test_jax_trajopt.py",
    "python examples/casadi_trajopt/trajopt.py": "tests/test_casadi_trajopt.py",
}
# Example scripts run here: the documented command with these arguments appended (later options win).
EXAMPLE_SIZES = {
    # --monte-carlo: the simulated cars that check each plan of `--risk best` (100,000 by default: 4 s of a
    # command's 9 s of CPU); the documented command, run as written, prints the published figures
    "examples/dr_rrt/plan.py": ["--iterations", "25", "--monte-carlo", "2000"],
    "examples/noise_sweep/sweep.py": ["--steps", "5", "--points", "2"],
}
# Files a documented command names that the repository does not hold: made in the temporary copy.
PLACEHOLDERS = {"model.yaml": ROOT / "specs" / "dubins.yaml", "my-templates": None}


# The pages compile the same specs again and again: the README's `compile specs/*.yaml`, `--check`, `basis` and
# `verify` of specs/bicycle.yaml (its central completion is the slowest build of the suite, ~12 s of CPU), its
# C block and Python blocks. build_system is a pure function of (spec, options): this module builds each pair
# once (a spec read from another page's copy is another spec: its path differs) and every command still
# reads, renders, writes and checks its files. The time budget is left out of the key: it decides only whether
# a build stops (treeringc/budget.py), never what it builds, so the blocks' generous builds and the commands'
# default ones are one. Errors are not kept (each call raises).
_BUILT: dict = {}
_build_system = pipeline.build_system


def build_system(spec, options: Options = Options(), progress=None):
    key = (spec, replace(options, budget=replace(options.budget, max_seconds=Budget.max_seconds)))
    if key not in _BUILT:
        _BUILT[key] = _build_system(spec, options, progress)
    return _BUILT[key]


# The blocks' own builds (not the documented commands, which run as written): a budget no loaded machine reaches,
# as tests/test_step_data.py gives the central bicycle (12 s of CPU; over the default 60 s wall under a load of 15).
GENEROUS = Budget(max_seconds=900.0)


@pytest.fixture(autouse=True)
def each_system_built_once(monkeypatch):
    """The CLI's build_system (imported when a command runs, or by build/batch.py at its import): the above."""
    monkeypatch.setattr(pipeline, "build_system", build_system)
    monkeypatch.setattr(batch, "build_system", build_system)


@dataclass(frozen=True)
class Block:
    doc: str
    line: int
    language: str
    text: str

    @property
    def first_line(self) -> str:
        return self.text.splitlines()[0].strip() if self.text.strip() else ""

    def __str__(self) -> str:
        return f"{self.doc}:{self.line}"


def _blocks():
    for path in DOCS:
        text = path.read_text()
        for match in FENCE.finditer(text):
            yield Block(str(path.relative_to(ROOT)), text.count("\n", 0, match.start()) + 1,
                        match.group(1).strip(), match.group(2))


BLOCKS = list(_blocks())


def _of(*languages):
    return [b for b in BLOCKS if b.language in languages]


def test_blocks_have_known_languages_and_output_is_not_a_command():
    assert BLOCKS, "no fenced blocks found"
    for block in BLOCKS:
        assert block.language in LANGUAGES, f"{block}: unknown block language {block.language!r}"
        if block.language in OUTPUT_LANGUAGES:
            found = LOOKS_LIKE_A_COMMAND.search(block.text)
            assert not found, f"{block}: a command in an output block (label it sh): {found.group(0)!r}"


# --- shell blocks --------------------------------------------------------------------------------------


def _commands(text: str):
    """Each command of a shell block as tokens: continuations joined, comments dropped, `&&` split."""
    for line in text.replace("\\\n", " ").splitlines():
        tokens = shlex.split(line, comments=True)
        while tokens:
            cut = tokens.index("&&") if "&&" in tokens else len(tokens)
            yield tokens[:cut]
            tokens = tokens[cut + 1:]


def _without_assignments(tokens):
    while tokens and re.fullmatch(r"[A-Z_]+=\S*", tokens[0]) and not tokens[0].startswith("_TREERINGC_COMPLETE"):
        tokens = tokens[1:]
    return tokens


def _kind(tokens) -> str:
    """What this test does with a command (see the module docstring)."""
    tokens = _without_assignments(tokens)
    text = " ".join(tokens)
    if tokens[0] == "pip":
        return "pip"
    if tokens[0] == "treeringc" or tokens[:3] == ["python", "-m", "treeringc.cli"]:
        return "treeringc"
    if any(t.startswith("_TREERINGC_COMPLETE=") or "_TREERINGC_COMPLETE=" in t for t in tokens):
        return "completion"
    if tokens[:2] == ["python", "-c"]:
        return "python -c"
    if tokens[0] == "python" and len(tokens) > 1 and tokens[1].startswith("bench/"):
        return "bench"
    if tokens[0] == "python" and len(tokens) > 1 and tokens[1] in EXAMPLE_SIZES:
        return "example"
    if any(text == key or text.startswith(key + " ") for key in MAPPED):
        return "mapped"
    return "unknown"


def _shell_commands():
    for block in _of("sh"):
        for tokens in _commands(block.text):
            yield block, tokens
    for block in _of("yaml"):   # shell steps of a documented CI job (`run: |`)
        data = yaml.safe_load(block.text)
        for step in data if isinstance(data, list) else []:
            if isinstance(step, dict) and "run" in step:
                for tokens in _commands(step["run"]):
                    yield block, tokens


def _inline_python_c():
    """`python -c "..."` written inline in the prose (a command a reader copies, like a fenced one)."""
    for path in DOCS:
        for code in re.findall(r"`(python -c \"[^`]*\")`", path.read_text()):
            yield str(path.relative_to(ROOT)), shlex.split(code)


def test_every_shell_command_is_run_or_mapped():
    unknown = [f"{block}: {' '.join(tokens)}" for block, tokens in _shell_commands() if _kind(tokens) == "unknown"]
    assert not unknown, "commands neither run by tests/test_docs_commands.py nor mapped in MAPPED:\n" + \
        "\n".join(unknown)


def test_every_mapping_is_used_and_names_a_test():
    used = {" ".join(_without_assignments(t)) for _, t in _shell_commands()}
    for key, target in MAPPED.items():
        name = re.search(r"tests/\w+\.py", target)
        assert name is None or (ROOT / name.group(0)).is_file(), target
        assert any(u == key or u.startswith(key + " ") for u in used), f"MAPPED entry {key!r} matches no command"


def test_pip_commands_install_from_a_clone_or_a_wheel():
    pips = [(b, _without_assignments(t)) for b, t in _shell_commands() if _kind(t) == "pip"]
    assert pips
    for block, tokens in pips:
        assert tokens[1] in ("install", "wheel"), f"{block}: {tokens}"
        targets = [t for t in tokens[2:] if t not in ("-e", "-q", "--no-deps")]
        if tokens[1] == "wheel":
            assert targets[0] == "." and targets[1:] in (["-w", "dist"], ["--wheel-dir", "dist"]), f"{block}: {tokens}"
            continue
        for target in targets:
            local = re.fullmatch(r"\.(?:\[([\w,-]+)\])?", target)
            wheel = re.fullmatch(r"(?:[\w./-]+/)?treeringc-\*\.whl", target)
            assert local or wheel, f"{block}: `pip install {target}` is neither the clone (.) nor a built wheel"
            extras = set(local.group(1).split(",")) if local and local.group(1) else set()
            assert extras <= EXTRAS, f"{block}: extras {extras - EXTRAS} are not in pyproject.toml"


@pytest.fixture(scope="module")
def workspaces(tmp_path_factory):
    """One temporary copy per page of what its commands read: specs, bench specs, examples, docs."""
    made = {}

    def workspace(doc: str) -> Path:
        if doc not in made:
            root = tmp_path_factory.mktemp(re.sub(r"\W", "_", doc))
            ignore = shutil.ignore_patterns("__pycache__", "generated", "*.pyc")
            for folder in ("specs", "bench/specs", "examples", "docs"):
                shutil.copytree(ROOT / folder, root / folder, ignore=ignore)
            for name, source in PLACEHOLDERS.items():
                (root / name).mkdir() if source is None else shutil.copy(source, root / name)
            made[doc] = root
        return made[doc]
    return workspace


def _env(**extra) -> dict:
    """The environment of a child process: this tree first on the path."""
    path = os.pathsep.join([str(ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p])
    return dict(os.environ, PYTHONPATH=path, **extra)


def _run_treeringc(tokens, cwd: Path):
    tokens = _without_assignments(tokens)
    args = tokens[3:] if tokens[0] == "python" else tokens[1:]
    stdin = stdout = None
    if "<" in args:
        k = args.index("<")
        stdin, args = (cwd / args[k + 1]).read_bytes(), args[:k] + args[k + 2:]
    if ">" in args:
        k = args.index(">")
        stdout, args = cwd / args[k + 1], args[:k] + args[k + 2:]
    expanded = []
    for a in args:
        expanded += sorted(glob.glob(a, root_dir=cwd)) if "*" in a else [a]
    result = CliRunner().invoke(main, expanded, input=stdin)
    if stdout is not None:
        stdout.write_bytes(result.stdout_bytes)
    return result


def _shell_cases():
    return [(b, t) for b, t in _shell_commands() if _kind(t) in ("treeringc", "completion", "python -c", "example")]


@pytest.mark.parametrize("doc", sorted({b.doc for b, _ in _shell_cases()}))
def test_documented_commands_run(doc, workspaces, monkeypatch):
    cwd = workspaces(doc)
    monkeypatch.chdir(cwd)
    env = _env(MPLBACKEND="Agg")
    for block, tokens in [(b, t) for b, t in _shell_cases() if b.doc == doc]:
        kind, shown = _kind(tokens), f"{block}: {' '.join(tokens)}"
        if kind == "treeringc":
            result = _run_treeringc(tokens, cwd)
            allowed = (0, 1) if {"--check", "--diff"} & set(tokens) else (0,)
            assert result.exit_code in allowed, f"{shown}\nexit {result.exit_code}\n{result.output}"
        elif kind == "completion":
            shell = re.search(r"_TREERINGC_COMPLETE=(\w+)", " ".join(tokens)).group(1)
            result = CliRunner().invoke(main, [], prog_name="treeringc", env={"_TREERINGC_COMPLETE": shell})
            assert result.exit_code == 0 and "treeringc" in result.output, shown
        elif kind == "python -c":
            done = subprocess.run([sys.executable, *_without_assignments(tokens)[1:]], env=env, cwd=cwd,
                                  capture_output=True, text=True, timeout=300)
            assert done.returncode == 0, f"{shown}\n{done.stderr}"
        else:
            tokens = _without_assignments(tokens)
            if "--plot" in tokens:
                pytest.importorskip("matplotlib")
            done = subprocess.run([sys.executable, *tokens[1:], *EXAMPLE_SIZES[tokens[1]]], env=env, cwd=cwd,
                                  capture_output=True, text=True, timeout=600)
            assert done.returncode == 0, f"{shown}\n{done.stdout}\n{done.stderr}"


def test_inline_python_c_commands_run():
    env = _env()
    for doc, tokens in _inline_python_c():
        done = subprocess.run([sys.executable, *tokens[1:]], env=env, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, f"{doc}: {' '.join(tokens)}\n{done.stderr}"


def test_bench_commands_name_scripts_with_a_smoke_entry_and_real_options():
    benches = [(b, _without_assignments(t)) for b, t in _shell_commands() if _kind(t) == "bench"]
    assert benches
    for block, tokens in benches:
        script = ROOT / tokens[1]
        assert script.is_file() and script.name in SMOKE, f"{block}: {tokens[1]} has no smoke entry"
        source = script.read_text()
        for option in (t for t in tokens[2:] if t.startswith("--")):
            assert f'"{option}"' in source, f"{block}: {tokens[1]} has no option {option}"


# --- Python blocks: examples of generated modules ------------------------------------------------------

def _constraint_of(doc: str) -> str:
    """The `constraints:` YAML block of a page (the README's disc), to add to the spec a Python block uses."""
    (block,) = [b for b in _of("yaml") if b.doc == doc and b.first_line == "constraints:"]
    return block.text


# (page, text the block contains) -> {module name: (spec, language, page whose `constraints:` block is added)}
PYTHON_BLOCKS = {
    ("README.md", "dubins.propagate(m0, steps=100)"): {"dubins": ("specs/dubins.yaml", "python", "")},
    ("README.md", "initial_moments_gaussian([0.1"): {"dubins_gaussian": ("specs/dubins_gaussian.yaml", "python", "")},
    ("README.md", '"disc"'): {"dubins": ("specs/dubins.yaml", "python", "README.md")},
    ("README.md", "import linear"): {"linear": ("specs/linear_gaussian.yaml", "python", "docs/risk-bounds.md")},
    ("README.md", "import unicycle_params"): {"unicycle_params": ("bench/specs/unicycle_params.yaml", "python", "")},
    ("docs/jax.md", "import unicycle_jax as car"): {"unicycle_jax": ("specs/unicycle_inputs.yaml", "jax", "")},
    ("docs/jax.md", "import unicycle_sweep_jax"): {"unicycle_sweep_jax": ("examples/noise_sweep/unicycle.yaml", "jax",
                                                                          "")},
}


def _python_entries(block: Block):
    return [k for k in PYTHON_BLOCKS if k[0] == block.doc and k[1] in block.text]


def test_every_python_block_has_one_entry():
    for block in _of("python"):
        assert len(_python_entries(block)) == 1, f"{block}: give it exactly one entry in PYTHON_BLOCKS"


def _write_module(name: str, spec: str, language: str, extra: str, directory: Path) -> None:
    text = (ROOT / spec).read_text()
    if extra:
        text += "\n" + _constraint_of(extra)
    system = build_system(load_spec_text(text.encode(), Path(spec).name), Options(budget=GENEROUS))
    (generated,) = render(system, language)
    (directory / f"{name}.py").write_text(generated.content)


@pytest.mark.parametrize("block", _of("python"), ids=str)
def test_python_block_runs(block, tmp_path):
    (key,) = _python_entries(block)
    modules = PYTHON_BLOCKS[key]
    if any(language == "jax" for _, language, _ in modules.values()):
        pytest.importorskip("jax")
    for name, (spec, language, extra) in modules.items():
        _write_module(name, spec, language, extra, tmp_path)
    (tmp_path / "block.py").write_text(block.text)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]))
    done = subprocess.run([sys.executable, "block.py"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, f"{block}\n{done.stderr}"


# --- C and C++ blocks -----------------------------------------------------------------------------------

# (page, text the block contains) -> (spec, central coordinates?, header the excerpt is checked against or None)
C_BLOCKS = {
    ("README.md", '#include "dubins.h"'): ("specs/dubins.yaml", None, None),
    ("docs/c-cpp.md", "void dubins_step(const double"): ("specs/dubins.yaml", None, "dubins.h"),
    ("docs/c-cpp.md", "dubins_to_raw"): ("specs/dubins.yaml", True, "dubins.h"),
    ("docs/c-cpp.md", "template <class Scalar = double> void initial_moments"): ("specs/dubins.yaml", None,
                                                                                  "dubins.hpp"),
    ("docs/c-cpp.md", "unicycle_params_prepare"): ("bench/specs/unicycle_params.yaml", None, "unicycle_params.h"),
    ("docs/c-cpp.md", "dubins_initial_moments_gaussian"): ("specs/dubins.yaml", None, "dubins.h"),
    ("docs/c-cpp.md", "bicycle_coefficient_text"): ("specs/bicycle.yaml", None, None),
}
ELIDED_STRUCT = re.compile(r"^typedef struct (\w+) \{\n.*?/\* \.\.\. \*/.*?\n\} \1;\n", re.M | re.S)


def _c_entry(block: Block):
    (key,) = [k for k in C_BLOCKS if k[0] == block.doc and k[1] in block.text]
    return C_BLOCKS[key]


def test_every_c_block_has_one_entry():
    for block in _of("c", "c++"):
        assert len([k for k in C_BLOCKS if k[0] == block.doc and k[1] in block.text]) == 1, \
            f"{block}: give it exactly one entry in C_BLOCKS"


def test_a_block_and_the_commands_share_the_build_of_a_spec(workspaces, monkeypatch):
    """A C block reads its spec as the README's commands read theirs (the same Spec: the same relative path
    and bytes), and a build under the blocks' generous budget serves the commands' default one."""
    monkeypatch.chdir(workspaces("README.md"))
    read_by_a_command = load_spec("specs/dubins.yaml")
    read_by_a_block = load_spec_text((ROOT / "specs" / "dubins.yaml").read_bytes(), "specs/dubins.yaml")
    assert read_by_a_block == read_by_a_command
    built = build_system(read_by_a_block, Options(budget=GENEROUS))
    assert build_system(read_by_a_command, Options()) is built
    assert build_system(read_by_a_command, Options(budget=Budget(max_moments=100))) is not built


@pytest.mark.parametrize("block", _of("c", "c++"), ids=str)
def test_c_block_compiles(block, tmp_path):
    cxx = block.language == "c++"
    compiler = shutil.which("g++" if cxx else "gcc") or pytest.skip("needs gcc/g++")
    spec, central, header = _c_entry(block)
    # read as the README's commands read it (`treeringc compile specs/*.yaml` in a copy of the checkout): the
    # same spec, so the same build (the central bicycle's); a generated file names only the spec's base name
    spec = load_spec_text((ROOT / spec).read_bytes(), spec)
    system = build_system(spec, Options(central=central, budget=GENEROUS))
    for generated in render(system, "cpp" if cxx else "c"):
        (tmp_path / generated.name).write_text(generated.content)
    text = block.text
    if header is not None:   # a header excerpt: declared again after the real header, so it must agree with it
        header_text = (tmp_path / header).read_text()
        for struct in ELIDED_STRUCT.finditer(text):   # an abbreviated struct cannot be declared again
            assert f"typedef struct {struct.group(1)} {{" in header_text, f"{block}: no struct {struct.group(1)}"
        text = ELIDED_STRUCT.sub("", text)
        if cxx:   # C++ would take a differing declaration for an overload: each must be the header's own
            flat = " ".join(header_text.split())
            for declaration in re.split(r";\s*", re.sub(r"/\*.*?\*/", "", block.text, flags=re.S)):
                declaration = " ".join(declaration.split())
                assert not declaration or declaration in flat, f"{block}: not in {header}: {declaration}"
            # ... and compiles again after it, but a default template argument may not be repeated
            text = f"namespace {system.name} {{\n" + text.replace("template <class Scalar = double>",
                                                                  "template <class Scalar>") + "}\n"
        text = f'#include "{header}"\n' + text
    source = tmp_path / ("snippet.cpp" if cxx else "snippet.c")
    source.write_text(text)
    flags = ["-std=c++17"] if cxx else ["-std=c99"]
    done = subprocess.run([compiler, *flags, "-Wall", "-Wextra", "-Werror", "-pedantic", "-I", str(tmp_path),
                           "-c", str(source), "-o", os.devnull], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{block}\n{done.stderr}"


# --- YAML blocks ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("block", _of("yaml"), ids=str)
def test_yaml_block_parses_and_a_complete_spec_compiles(block):
    data = yaml.safe_load(block.text)
    if isinstance(data, dict) and {"treeringc", "name", "states", "moments"} <= set(data):
        build_system(load_spec_text(block.text.encode(), "doc.yaml"))


def test_documented_pre_commit_hook_runs(tmp_path, monkeypatch):
    configs = [b for b in _of("yaml") if "treeringc-check" in b.text]
    assert configs, "docs/build.md shows a pre-commit configuration"
    monkeypatch.chdir(tmp_path)
    for block in configs:
        config = yaml.safe_load(block.text)
        for repo in config["repos"] if isinstance(config, dict) else config:
            assert repo["repo"] == "local" or "rev" in repo and not repo["repo"].startswith("https://"), \
                f"{block}: a repository that users can reach (repo: local, or a path to a clone)"
            for hook in repo["hooks"]:
                command = shlex.split(hook["entry"]) + list(hook.get("args", []))
                assert command[0] == "treeringc" and hook.get("pass_filenames") is False, f"{block}: {hook}"
                spec = command[command.index("--check") + 1]
                (tmp_path / spec).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(ROOT / spec, tmp_path / spec)
                runner = CliRunner()
                assert runner.invoke(main, command[1:]).exit_code == 1                  # nothing generated yet
                assert runner.invoke(main, [a for a in command[1:] if a != "--check"]).exit_code == 0
                assert runner.invoke(main, command[1:]).exit_code == 0                  # up to date
