"""Issue 30, the generated modules' interface: one signature per output helper in every form (raw/central,
numpy/JAX), one violation convention (halfspace_risk: a . p + b > 0, with violation="<=" the old one), the
float32 warning of the JAX module, NAME_jax.py beside NAME.py, type hints, __all__ and a docstring example
that runs, states named mean and cov, refused run-time input (a normal start that is no normal law, NaN or
non-number constraint arguments) in Python, JAX, C and C++, and C/C++ NAME_initial_moments_default of
parametric initial laws."""
from __future__ import annotations

import doctest
import importlib
import inspect
import math
import os
import subprocess
import sys
import typing
from pathlib import Path

import numpy as np
import pytest

from c_harness import CXX_FLAGS, C_FLAGS, compile_cached, compiler, write_generated
from conftest import import_generated, system_of
from treeringc import render
from treeringc.cli import run as cli_run
from treeringc.pipeline import Options

ROOT = Path(__file__).resolve().parent.parent
jax = pytest.importorskip("jax")
jax.config.update("jax_enable_x64", True)

# a linear system with an output block, a constraint and (PARAMETRIC) run-time parameters that enter the
# dynamics, a disturbance and an initial law
PARAMETRIC = """treeringc: 1
name: lin
parameters:
  a: {default: 0.9}
  s: {default: 0.1}
  s0: {default: 0.5}
states:
  x: x + v + w
  v: a*v + w
disturbances:
  w: {dist: normal, mean: 0, std: s}
initial:
  x: {dist: normal, mean: 1, std: s0}
  v: {dist: uniform, low: -0.5, high: 0.5}
dependent: [[x, v]]
moments: [{order: 2, of: [x, v]}]
outputs: {mean: [x, v], covariance: [x, v]}
constraints:
  wall: {violated_if: "x - ox > 0", args: [ox]}
"""
NUMERIC = (PARAMETRIC.replace("parameters:\n  a: {default: 0.9}\n  s: {default: 0.1}\n  s0: {default: 0.5}\n", "")
           .replace("a*v", "0.9*v").replace("std: s}", "std: 0.1}").replace("std: s0", "std: 0.5"))
# the output helpers whose arguments must agree between forms and libraries
HELPERS = ("step", "propagate", "initial_moments", "initial_moments_gaussian", "mean", "covariance",
           "halfspace_risk", "constraint_moments", "risk", "risk_bound", "boole_bound", "to_raw", "from_raw")
TYPING_NAMES = {"Mapping", "Optional", "Sequence", "Tuple", "ArrayLike", "Callable", "Any"}


def _module(tmp_path, text, central, language):
    directory = tmp_path / f"{language}_{central}"
    directory.mkdir(exist_ok=True)
    return import_generated(system_of(text, Options(central=central)), directory, language)


@pytest.fixture(scope="module")
def modules(tmp_path_factory):
    """(parametric, central, language) -> module, for both specs, both forms and both libraries."""
    made = {}
    for parametric in (False, True):
        folder = tmp_path_factory.mktemp(f"api_{parametric}")
        for central in (False, True):
            for language in ("python", "jax"):
                made[(parametric, central, language)] = _module(folder, PARAMETRIC if parametric else NUMERIC,
                                                                central, language)
    return made


def _shape(function):
    """What a caller sees of a signature: names, kinds and defaults (not the type hints, which name the library)."""
    return [(p.name, p.kind, p.default) for p in inspect.signature(function).parameters.values()]


# What the JAX module's propagate takes beyond the numpy module's: keyword-only, for reverse mode's memory
# (the last step's moments only, or a function of each step's; docs/jax.md), after every shared argument
JAX_PROPAGATE_EXTRAS = [("observe", inspect.Parameter.KEYWORD_ONLY, None), ("final", inspect.Parameter.KEYWORD_ONLY, False)]


def _without_jax_extras(name, form, shape):
    if name != "propagate" or form[-1] != "jax":
        return shape
    assert shape[-2:] == JAX_PROPAGATE_EXTRAS, shape
    return shape[:-2]


# --- 1. one signature per helper ---------------------------------------------------------------------------
@pytest.mark.parametrize("parametric", [False, True])
def test_every_helper_takes_the_same_arguments_in_every_form_and_library(modules, parametric):
    group = {key[1:]: module for key, module in modules.items() if key[0] == parametric}
    for name in HELPERS:
        shapes = {form: _without_jax_extras(name, form, _shape(getattr(module, name)))
                  for form, module in group.items() if hasattr(module, name)}
        assert len(shapes) >= 2, name
        assert len({repr(shape) for shape in shapes.values()}) == 1, (name, shapes)
        takes_params = any(p[0] == "params" for p in next(iter(shapes.values())))
        if name not in ("risk_bound", "boole_bound", "to_raw", "from_raw"):
            assert takes_params == parametric, name


def test_jax_propagate_is_annotated_with_what_an_observation_returns(modules):
    """observe= may return any pytree (a dict of the mean and one moment here), so the JAX propagate's return hint is
    Any, while the numpy module's, which returns the trajectory alone, names its array type."""
    for (parametric, central, language), module in modules.items():
        hint = typing.get_type_hints(module.propagate)["return"]
        if language != "jax":
            assert hint is not typing.Any, (parametric, central)
            continue
        assert hint is typing.Any, (parametric, central)
        m0 = module.initial_moments()
        seen = module.propagate(m0, 3, observe=lambda m: {"mean": module.mean(m), "last": m[..., -1]})
        assert isinstance(seen, dict) and seen["mean"].shape[0] == 4


def test_central_numpy_covariance_takes_and_checks_params(modules):
    module = modules[(True, True, "python")]
    m = module.propagate(module.initial_moments(), 2)
    np.testing.assert_array_equal(module.covariance(m, params=module.DEFAULT_PARAMETERS), module.covariance(m))
    with pytest.raises(ValueError, match="parameter"):
        module.covariance(m, params={**module.DEFAULT_PARAMETERS, "s": -1.0})


# --- 2. one violation convention --------------------------------------------------------------------------
@pytest.mark.parametrize("language", ["python", "jax"])
@pytest.mark.parametrize("central", [False, True])
def test_halfspace_risk_is_violated_when_a_p_plus_b_is_positive(modules, central, language):
    module = modules[(False, central, language)]
    m = np.asarray(module.propagate(module.initial_moments(), 3))
    mu, cov = np.asarray(module.mean(m)), np.asarray(module.covariance(m))
    a, b = np.array([1.0, 0.5]), -3.0
    g_mean, g_var = mu @ a + b, np.einsum("ti,tij,tj->t", np.broadcast_to(a, mu.shape), cov,
                                          np.broadcast_to(a, mu.shape))
    np.testing.assert_allclose(module.halfspace_risk(m, a, b), module.risk_bound(g_mean, g_var), rtol=1e-12)
    # the old convention, P(a . p + b <= 0), bit for bit what the old code gave
    old = np.where(g_mean < 0, 1.0, np.where(g_var + g_mean**2 > 0, g_var / (g_var + g_mean**2), 1.0))
    np.testing.assert_allclose(module.halfspace_risk(m, a, b, violation="<="), old, rtol=1e-12)
    np.testing.assert_allclose(module.halfspace_risk(m, -a, 3.0, violation="<="), module.risk_bound(g_mean, g_var),
                               rtol=1e-12)   # both spellings, one bound: a . p + b > 0 is -a . p - b < 0
    assert 0.0 < float(np.min(module.halfspace_risk(m, a, b))) < 1.0
    np.testing.assert_array_equal(module.halfspace_risk(m, a, b, violation="<="), module.halfspace_risk(m, -a, -b))
    with pytest.raises(ValueError, match="violation"):
        module.halfspace_risk(m, a, b, violation="<")
    assert "a . p + b > 0" in module.halfspace_risk.__doc__ and 'violation="<="' in module.halfspace_risk.__doc__


# --- 3. the float32 warning -------------------------------------------------------------------------------
def test_jax_module_warns_once_at_import_when_x64_is_off(tmp_path):
    (generated,) = render(system_of(NUMERIC), "jax")
    (tmp_path / generated.name).write_text(generated.content)
    script = ("import warnings\nwith warnings.catch_warnings(record=True) as caught:\n    warnings.simplefilter('always')\n"
              "    import lin_jax\n    import lin_jax\n"
              "print(len(caught)); print(caught[0].category.__name__ if caught else ''); print(caught[0].message if caught else '')")
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    for x64, count in (("0", "1"), ("1", "0")):
        done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=120,
                              env={**env, "JAX_ENABLE_X64": x64, "JAX_PLATFORMS": "cpu"})
        assert done.returncode == 0, done.stderr
        lines = done.stdout.splitlines()
        assert lines[0] == count, done.stdout
        if count == "1":
            assert lines[1] == "UserWarning" and "jax_enable_x64" in lines[2] and "7 significant digits" in lines[2]


# --- 4. NAME.py and NAME_jax.py -----------------------------------------------------------------------------
def test_python_and_jax_targets_write_different_files(tmp_path):
    spec = tmp_path / "lin.yaml"
    spec.write_text(NUMERIC)
    for language in ("python", "jax"):
        assert cli_run(["compile", str(spec), "--lang", language, "-o", str(tmp_path / "gen"), "-q"]) == 0
    assert sorted(p.name for p in (tmp_path / "gen").iterdir()) == ["lin.py", "lin_jax.py"]
    assert "in JAX" in (tmp_path / "gen" / "lin_jax.py").read_text().split("\n", 1)[0]
    assert "in JAX" not in (tmp_path / "gen" / "lin.py").read_text().split("\n", 1)[0]


# --- 5. type hints, __all__, the docstring's example --------------------------------------------------------
def test_modules_export_their_public_names_with_type_hints_and_a_running_example(modules, tmp_path, monkeypatch):
    for (parametric, central, language), module in modules.items():
        public = {name for name, value in vars(module).items() if not name.startswith("_")
                  and not inspect.ismodule(value) and name not in TYPING_NAMES and name != "annotations"}
        assert sorted(module.__all__) == sorted(public), (parametric, central, language)
        assert "np" not in module.__all__ and "warnings" not in module.__all__
        for name in HELPERS:
            if hasattr(module, name):
                hints = typing.get_type_hints(getattr(module, name))
                assert "return" in hints, name
                assert set(inspect.signature(getattr(module, name)).parameters) <= set(hints) | {"point", "args"}, name
        # the example imports the module by its file name: give it that name
        name = "lin_jax" if language == "jax" else "lin"
        folder = tmp_path / f"{parametric}_{central}_{language}"
        folder.mkdir()
        (folder / f"{name}.py").write_text(Path(module.__file__).read_text())
        monkeypatch.syspath_prepend(str(folder))
        sys.modules.pop(name, None)
        imported = importlib.import_module(name)
        assert f">>> import {name}\n" in imported.__doc__
        result = doctest.testmod(imported, verbose=False)
        assert result.attempted == 3 and result.failed == 0, (parametric, central, language)
        sys.modules.pop(name, None)


# --- 6. states named mean and cov ---------------------------------------------------------------------------
@pytest.mark.parametrize("language", ["python", "jax"])
def test_states_named_mean_and_cov_are_points_of_a_normal_start(tmp_path, language):
    text = ("treeringc: 1\nname: mc\nstates:\n  mean: mean + cov + w\n  cov: 0.5*cov\n"
            "disturbances:\n  w: {dist: normal, std: 0.1}\nmoments: [{order: 2, of: [mean, cov]}]\n")
    module = import_generated(system_of(text), tmp_path, language)
    m = np.asarray(module.initial_moments_gaussian([1.0], [[0.25]], states=("mean",), cov=2.0))
    assert m[module.INDEX["mean"]] == 1.0 and m[module.INDEX["cov"]] == 2.0
    assert m[module.INDEX["mean^2"]] == pytest.approx(1.25)
    np.testing.assert_array_equal(np.asarray(module.initial_moments(mean=1.0, cov=2.0))[module.INDEX["cov"]], 2.0)


# --- 7. refused run-time input ------------------------------------------------------------------------------
BAD_NORMALS = [
    ([1.0, 0.5], [[-0.1, 0.0], [0.0, 0.1]], "negative variance"),
    ([1.0, 0.5], [[0.1, 0.2], [0.0, 0.1]], "beyond"),
    ([math.nan, 0.5], [[0.1, 0.0], [0.0, 0.1]], "finite"),
    ([1.0, 0.5], [[0.1, math.nan], [0.0, 0.1]], "finite"),
    ([1.0, 0.5], [[math.inf, 0.0], [0.0, 0.1]], "finite"),
]


@pytest.mark.parametrize("central", [False, True])
@pytest.mark.parametrize("language", ["python", "jax"])
def test_a_normal_start_that_is_no_normal_law_is_refused(modules, central, language):
    module = modules[(False, central, language)]
    for mean, cov, why in BAD_NORMALS:
        with pytest.raises(ValueError, match=why):
            module.initial_moments_gaussian(mean, cov)
    # a perfect correlation, within rounding, is a normal law
    s = np.array([0.1, 0.3])
    assert np.all(np.isfinite(np.asarray(module.initial_moments_gaussian([1.0, 0.5], np.outer(s, s)))))


def test_jax_normal_start_traced_makes_an_invalid_normal_nan(modules):
    module = modules[(False, True, "jax")]
    start = jax.jit(lambda cov: module.initial_moments_gaussian(jax.numpy.array([1.0, 0.5]), cov))
    assert np.all(np.isnan(np.asarray(start(jax.numpy.array([[-0.1, 0.0], [0.0, 0.1]])))[2:]))
    assert np.all(np.isfinite(np.asarray(start(jax.numpy.array([[0.1, 0.0], [0.0, 0.1]])))))


@pytest.mark.parametrize("central", [False, True])
@pytest.mark.parametrize("language", ["python", "jax"])
def test_a_nan_or_non_number_constraint_argument_is_refused(modules, central, language):
    module = modules[(False, central, language)]
    m = module.initial_moments()
    assert 0.0 < float(module.risk(m, "wall", ox=3.0)) < 1.0
    for bad, why in ((math.nan, "NaN"), (None, "number"), ("3", "number"), ([1.0, math.nan], "NaN")):
        with pytest.raises(ValueError, match=why):
            module.risk(m, "wall", ox=bad)
        with pytest.raises(ValueError, match=why):
            module.constraint_moments(m, "wall", ox=bad)


# --- 7 and 8 in C and C++ -----------------------------------------------------------------------------------
C_MAIN = r"""
#include <math.h>
#include <stdio.h>
#include "lin.h"

int main(void)
{
    double m[LIN_N_MOMENTS], ox = NAN, mean[2] = {1.0, 0.5};
    const double bad[4][4] = {{-0.1, 0, 0, 0.1}, {0.1, 0.2, 0, 0.1}, {0.1, NAN, 0, 0.1}, {INFINITY, 0, 0, 0.1}};
    const double good[4] = {0.01, 0.03, 0, 0.09};
    lin_coeffs c;
    size_t k;
    int i;
    if (lin_prepare(NULL, &c) != 0) return 1;
    lin_initial_moments_default(&c, m);
    printf("default");
    for (k = 0; k < LIN_N_MOMENTS; ++k) printf(" %.17g", m[k]);
    printf("\ncodes");
    for (i = 0; i < 4; ++i) printf(" %d", lin_initial_moments_gaussian(mean, bad[i], NULL, m));
    mean[0] = NAN;
    printf(" %d", lin_initial_moments_gaussian(mean, good, NULL, m));
    mean[0] = 1.0;
    printf(" %d", lin_initial_moments_gaussian(mean, good, NULL, m));
    lin_initial_moments_default(&c, m);
    printf("\nrisk %g %g %g\n", lin_risk_wall(&c, m, &ox, LIN_RISK_CANTELLI), lin_risk_wall(&c, m, &ox, LIN_RISK_GAUSS),
           lin_chance_bound(-1.0, NAN, LIN_RISK_VP));
    return 0;
}
"""
CPP_MAIN = r"""
#include <cmath>
#include <cstdio>
#include <limits>
#include "lin.hpp"

int main()
{
    double m[lin::kNumMoments], mean[2] = {1.0, 0.5};
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    const double bad[4][4] = {{-0.1, 0, 0, 0.1}, {0.1, 0.2, 0, 0.1}, {0.1, nan, 0, 0.1}, {inf, 0, 0, 0.1}};
    const double good[4] = {0.01, 0.03, 0, 0.09};
    double ox = nan;
    lin::coeffs<double> c;
    if (lin::prepare<double>(nullptr, &c) != 0) return 1;
    lin::initial_moments_default(&c, m);
    std::printf("default");
    for (double v : m) std::printf(" %.17g", v);
    std::printf("\ncodes");
    for (const auto &cov : bad) std::printf(" %d", lin::initial_moments_gaussian<double>(mean, cov, nullptr, m));
    mean[0] = nan;
    std::printf(" %d", lin::initial_moments_gaussian<double>(mean, good, nullptr, m));
    mean[0] = 1.0;
    std::printf(" %d", lin::initial_moments_gaussian<double>(mean, good, nullptr, m));
    lin::initial_moments_default(&c, m);
    std::printf("\nrisk %g %g %g\n", lin::risk_wall(&c, m, &ox, lin::kRiskCantelli), lin::risk_wall(&c, m, &ox, lin::kRiskGauss),
                lin::chance_bound(-1.0, nan, lin::kRiskVP));
    return 0;
}
"""


def _c_family_run(tmp_path, language, central):
    tool = compiler("gcc" if language == "c" else "g++")
    if tool is None:
        pytest.skip(f"no {language} compiler")
    system = system_of(PARAMETRIC, Options(central=central))
    write_generated(system, language, tmp_path)
    if language == "c":
        (tmp_path / "main.c").write_text(C_MAIN)
        command = [tool, *C_FLAGS, "-O1", "main.c", "lin.c", "-o", "driver", "-lm"]
    else:
        (tmp_path / "main.cpp").write_text(CPP_MAIN)
        command = [tool, *CXX_FLAGS, "-O1", "main.cpp", "-o", "driver"]
    executable = compile_cached(command, cwd=tmp_path)
    done = subprocess.run([str(executable)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    rows = {line.split()[0]: line.split()[1:] for line in done.stdout.splitlines()}
    return system, rows


@pytest.mark.slow
@pytest.mark.parametrize("central", [False, True])
@pytest.mark.parametrize("language", ["c", "cpp"])
def test_c_family_refuses_bad_normals_gives_nan_risk_and_a_parametric_default(tmp_path, modules, language, central):
    system, rows = _c_family_run(tmp_path, language, central)
    python = modules[(True, central, "python")]
    np.testing.assert_allclose([float(v) for v in rows["default"]], python.initial_moments(), rtol=1e-15, atol=1e-17)
    assert rows["codes"] == ["2", "2", "2", "2", "2", "0"]
    assert all(math.isnan(float(v)) for v in rows["risk"])


def test_c_header_documents_the_new_codes():
    (header, _) = render(system_of(PARAMETRIC), "c")
    text = header.content
    assert "void lin_initial_moments_default(const lin_coeffs *c, double *m);" in text
    assert "or 2, with m\n   untouched, when mean and cov are no normal law" in text
    docs = (ROOT / "docs" / "c-cpp.md").read_text()
    assert "returns 2" in docs and "initial_moments_default(const NAME_coeffs" in docs
