"""The per-moment factor rows of the Python-family start functions (_LAW_FACTORS, _GROUP_FACTORS) printed as
text above FACTOR_ROWS_AS_TEXT moments (backends/shared/python_family.py; issue 29: CPython compiles thousands
of nested tuple literals in quadratic time, most of the order-8 car's import). Here the threshold is lowered to
0 so that small specs take the text form: the decoded tables equal the literal ones of the default module,
and the start functions give the same moments bit for bit, raw and central (numpy; JAX and CasADi print them through the same macro)."""
from __future__ import annotations

import importlib.util
import itertools

import numpy as np
import pytest

from conftest import ROOT, system_of
from treeringc import render
from treeringc.backends.shared import python_family
from treeringc.options import Options

SPECS = ["dubins.yaml", "dubins_gaussian.yaml", "linear_gaussian.yaml"]
_names = itertools.count()


def module_of(system, language, directory):
    (file,) = render(system, language, options=Options(central=system.central))
    path = directory / f"factor_text_{next(_names)}.py"
    path.write_text(file.content)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, file.content


def starts(module):
    """The spec's start (or a point start where a state has no law) and a normal start of every state."""
    try:
        found = {"initial_moments": np.asarray(module.initial_moments())}
    except ValueError:                  # states without a law need a point
        found = {"initial_moments": np.asarray(module.initial_moments(**{s: 0.3 for s in module.DECLARED_STATES}))}
    k = len(module.DECLARED_STATES)
    rng = np.random.default_rng(1)
    a = rng.normal(size=(k, k)) * 0.1
    mean, cov = rng.normal(size=k) * 0.2, a @ a.T + 0.01 * np.eye(k)
    try:
        found["gaussian"] = np.asarray(module.initial_moments_gaussian(mean, cov))
    except ValueError:                  # a correlation the system treats as independent: a diagonal cov
        found["gaussian"] = np.asarray(module.initial_moments_gaussian(mean, np.diag(np.diag(cov))))
    return found


# numpy only: JAX's and CasADi's modules print the rows through the same macro (shared/python_family.jinja)
CASES = [(spec, "python") for spec in SPECS]


@pytest.mark.parametrize("central", [False, True], ids=["raw", "central"])
@pytest.mark.parametrize("spec, language", CASES)
def test_factor_rows_as_text_decode_to_the_literal_tables(spec, language, central, tmp_path, monkeypatch):
    system = system_of(ROOT / "specs" / spec, Options(central=central))
    literal, literal_text = module_of(system, language, tmp_path)
    monkeypatch.setattr(python_family, "FACTOR_ROWS_AS_TEXT", 0)
    text, text_text = module_of(system, language, tmp_path)
    assert "_LAW_FACTORS = (" in literal_text and "_LAW_FACTORS = _factor_rows((" in text_text
    assert text._LAW_FACTORS == literal._LAW_FACTORS and text._GROUP_FACTORS == literal._GROUP_FACTORS
    assert len(text._LAW_FACTORS) == system.n_moments
    want, got = starts(literal), starts(text)
    assert set(got) == set(want)
    for name in want:
        assert np.array_equal(got[name], want[name]), name
