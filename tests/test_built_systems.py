"""conftest.built_system, the run's shared store of built systems: it serves the IR build_system makes, keyed so
that another spec, other options or other compiler sources never read an entry, and keeps no failure."""
from __future__ import annotations

import pickle
from pathlib import Path

import pytest

import conftest
from conftest import ROOT, SYSTEMS_DIRECTORY, built_system, system_of
from treeringc import build_system, load_spec, load_spec_text, render
from treeringc.errors import TreeringcError
from treeringc.options import LANGUAGES, Budget
from treeringc.pipeline import Options

DUBINS = ROOT / "specs" / "dubins.yaml"


@pytest.fixture
def store(tmp_path, monkeypatch) -> Path:
    """A store of this test's own, empty."""
    monkeypatch.setenv(SYSTEMS_DIRECTORY, str(tmp_path))
    return tmp_path


def _entries(store: Path):
    return sorted(store.glob("*.pickle"))


@pytest.mark.parametrize("path", [DUBINS, ROOT / "specs" / "car_sde.yaml",
                                  ROOT / "specs" / "approximate" / "logistic_gamma.yaml"], ids=lambda p: p.stem)
def test_an_entry_read_back_is_the_built_system_and_renders_the_same_files(path, store):
    """The pickled IR is equal to the one built, and every target renders the same bytes from it (a discrete,
    a continuous-time and an approximate spec, in the coordinates the suite's helpers give them)."""
    spec = load_spec(str(path))
    options = Options(central=False) if spec.central is None else Options()
    built = built_system(spec, options)
    (entry,) = _entries(store)
    read = built_system(spec, options)
    assert read is not built and read == built == build_system(spec, options)
    assert pickle.loads(entry.read_bytes()) == built
    for language in LANGUAGES:
        assert render(read, language) == render(built, language), language


def test_an_entry_is_read_not_rebuilt(store, monkeypatch):
    """A second call reads the entry: build_system is not called again."""
    spec = load_spec(str(DUBINS))
    first = built_system(spec)
    calls = []
    monkeypatch.setattr(conftest, "build_system", lambda *args: calls.append(args))
    assert built_system(spec) == first and not calls


def test_another_spec_other_options_or_other_sources_make_another_entry(store, monkeypatch):
    spec = load_spec(str(DUBINS))
    built_system(spec, Options(central=False))
    built_system(spec, Options(central=True))
    renamed = load_spec_text(DUBINS.read_bytes(), "other.yaml")          # the same text from another file
    built_system(renamed, Options(central=False))
    assert len(_entries(store)) == 3
    monkeypatch.setattr(conftest, "_compiler_digest", lambda: b"other compiler sources")
    built_system(spec, Options(central=False))
    assert len(_entries(store)) == 4


def test_the_time_budget_does_not_key_an_entry(store):
    """--max-seconds decides only whether a build stops (treeringc/budget.py): one entry serves both."""
    spec = load_spec(str(DUBINS))
    built_system(spec, Options(budget=Budget(max_seconds=900.0)))
    built_system(spec, Options())
    assert len(_entries(store)) == 1
    built_system(spec, Options(budget=Budget(max_moments=100)))      # a limit that can change the outcome
    assert len(_entries(store)) == 2


def test_a_failure_is_not_kept(store):
    spec = load_spec_text(b"treeringc: 1\nname: grows\nstates:\n  x: x^2 + w\n"
                          b"disturbances:\n  w: {dist: normal, mean: 0, std: 1}\nmoments: [x]\n", "grows.yaml")
    for _ in range(2):
        with pytest.raises(TreeringcError, match="degree"):
            built_system(spec, Options(budget=Budget(max_degree=8)))
    assert not _entries(store)


def test_the_compiler_digest_covers_every_source_file(tmp_path, monkeypatch):
    """An edit to any treeringc module (here a copy of the package with one byte changed) changes the key."""
    import shutil

    import treeringc

    package = Path(treeringc.__file__).resolve().parent
    copy = tmp_path / "treeringc"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    original = conftest._compiler_digest()
    digests = []
    for edit in (None, "algebra/treering.py"):
        if edit:
            (copy / edit).write_text((copy / edit).read_text() + "\n")
        monkeypatch.setattr(treeringc, "__file__", str(copy / "__init__.py"))
        conftest._compiler_digest.cache_clear()
        digests.append(conftest._compiler_digest())
    conftest._compiler_digest.cache_clear()
    assert digests[0] != digests[1]
    assert digests[0] == original   # by paths inside the package: the unedited copy's is the package's


def test_system_of_reads_the_run_store():
    """The suite's helper serves through the store (the controller made it): its entry is there."""
    system = system_of(DUBINS, Options(central=False))
    spec = load_spec(str(DUBINS))
    assert Path(conftest.os.environ[SYSTEMS_DIRECTORY]).is_dir()
    assert built_system(spec, Options(central=False)) == system
