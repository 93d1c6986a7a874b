"""Hostile and tricky specs beyond the error catalogue: what must work, what must never run, what must
never collide."""
from __future__ import annotations

import numpy as np
import pytest
import sympy
from click.testing import CliRunner

from conftest import import_generated, system_of
from error_catalog import law, spec
from treeringc import SpecError, TreeringcError, load_spec_text
from treeringc.cli import main
from treeringc.frontend.expr import Limits
from treeringc.backends.shared.terms import comment_lines
from treeringc.backends.escape import c_comment, py_doc


def load(text: str, limits: Limits = Limits()):
    return load_spec_text(text.encode(), "spec.yaml", limits)


def law_params(text: str):
    return dict(load(law(text)).disturbances)["w"].params


# --- numbers ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("text, value", [
    ("1e-3", sympy.Rational(1, 1000)), ("2.5E+4", sympy.Integer(25000)), ("-0.5", sympy.Rational(-1, 2)),
    (".5", sympy.Rational(1, 2)), ("1.", sympy.Integer(1)), ("0.1", sympy.Rational(1, 10)),
    ("'3'", sympy.Integer(3)), ("2*pi", 2 * sympy.pi),
])
def test_numbers_yaml_11_would_misread_are_read_exactly(text, value):
    params = dict(law_params(f"{{dist: normal, mean: {text}, var: 1}}"))
    assert params["mean"] == value


def test_parameters_that_are_expressions_compile(tmp_path):
    """mean: pi/2 (an exact expression, not a literal) reaches the moment values: E[x_t] = t pi / 2."""
    module = import_generated(system_of(law("{dist: normal, mean: pi/2, std: 0.1}") + "initial: {x: 0}\n"), tmp_path)
    trajectory = module.propagate(module.initial_moments(), steps=3)
    np.testing.assert_allclose(trajectory[:, 0], np.arange(4) * np.pi / 2, rtol=1e-14)


def test_std_becomes_an_exact_variance():
    assert dict(law_params("{dist: normal, std: 1e-3}"))["var"] == sympy.Rational(1, 10**6)


# --- names SymPy would have claimed --------------------------------------------------------------------

def test_state_E_and_disturbance_beta_are_ordinary_names_end_to_end(tmp_path):
    """E[E_t] = 0.5 t and E[E_t^2] = t + 0.25 t^2 for E_{t+1} = E_t + beta_t, beta ~ N(0.5, 1), E_0 = 0."""
    text = spec(states="states:\n  E: E + beta\n", disturbances="disturbances:\n  beta: {dist: normal, mean: 0.5, std: 1}\n",
                moments="moments: [E, E^2]\n", extra="initial: {E: 0}\n")
    module = import_generated(system_of(text), tmp_path)
    trajectory = module.propagate(module.initial_moments(), steps=6)
    t = np.arange(7.0)
    np.testing.assert_allclose(trajectory[:, module.INDEX["E"]], 0.5 * t, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(trajectory[:, module.INDEX["E^2"]], t + 0.25 * t**2, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["E", "I", "S", "N", "gamma", "beta", "Q", "O", "zeta"])
def test_sympy_globals_are_plain_real_symbols_when_declared(name):
    loaded = load(spec(states=f"states:\n  {name}: 2*{name} + w\n", moments=f"moments: [{name}]\n"))
    (state,) = loaded.states
    assert state.update.expr == 2 * sympy.Symbol(name, real=True) + sympy.Symbol("w", real=True)


@pytest.mark.parametrize("name", ["E", "I", "S", "N", "gamma", "beta", "oo", "zoo", "nan", "Symbol"])
def test_sympy_globals_are_undeclared_names_otherwise(name):
    with pytest.raises(SpecError, match=f"undeclared name '{name}'"):
        load(spec(states=f"states:\n  x: x + {name}*w\n"))


def test_only_pi_is_predefined():
    loaded = load(spec(states="states:\n  x: x + pi*w\n"))
    assert loaded.states[0].update.expr.has(sympy.pi)


# --- no collision between x1 and x^11 ---------------------------------------------------------------------

def test_state_x1_next_to_moment_x_pow_11_stays_distinct(tmp_path):
    """The published TreeRing named E[x^11] and E[x1] alike. Here x_{t+1} = x_t / 2 (x_0 = 1, so
    E[x^11] = 2^(-11 t)) and x1_{t+1} = x1_t + w_t with w ~ N(1, 1) (x1_0 = 0, so E[x1] = t)."""
    text = spec(states="states:\n  x: x/2\n  x1: x1 + w\n", disturbances="disturbances:\n  w: {dist: normal, mean: 1, std: 1}\n",
                moments="moments: [x^11, x1, x*x1]\n", extra="initial: {x: 1, x1: 0}\n")
    system = system_of(text)
    assert len(set(system.moments)) == len(system.moments)
    assert {"x^11", "x1"} <= set(system.moments)
    module = import_generated(system, tmp_path)
    trajectory = module.propagate(module.initial_moments(), steps=4)
    t = np.arange(5.0)
    np.testing.assert_allclose(trajectory[:, module.INDEX["x^11"]], 2.0 ** (-11 * t), rtol=1e-12)
    np.testing.assert_allclose(trajectory[:, module.INDEX["x1"]], t, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(trajectory[:, module.INDEX["x*x1"]], 2.0 ** (-t) * t, rtol=1e-12, atol=1e-12)


# --- nothing is executed ----------------------------------------------------------------------------------

@pytest.mark.parametrize("update", [
    "__import__('os').system('touch {marker}')",
    "open('{marker}', 'w')",
    "x.__class__.__init__.__globals__['os'].system('touch {marker}')",
    "().__class__.__bases__[0].__subclasses__()",
    "eval('open(\"{marker}\", \"w\")')",
    "exec('import os') + x",
])
def test_code_in_expressions_is_rejected_without_side_effect(update, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "marker"
    text = spec(states="states:\n  x: \"" + update.format(marker=marker).replace('"', '\\"') + "\"\n")
    (tmp_path / "spec.yaml").write_text(text)
    with pytest.raises(SpecError):
        load(text)
    result = CliRunner().invoke(main, ["compile", "spec.yaml", "-o", "out"])
    assert result.exit_code == 2, result.output
    assert not marker.exists()
    assert not (tmp_path / "out").exists()


def test_python_yaml_tag_is_rejected_without_side_effect(tmp_path):
    marker = tmp_path / "marker"
    text = law(f"!!python/object/apply:os.system ['touch {marker}']")
    with pytest.raises(SpecError, match="YAML tag"):
        load(text)
    assert not marker.exists()


# --- reserved names ---------------------------------------------------------------------------------------

def _declaring(kind: str, name: str) -> str:
    quoted = f'"{name}"'  # quoted, so that NULL and True reach the name rules as text
    return {
        "state": spec(states=f"states:\n  x: x + w\n  {quoted}: x\n"),
        "disturbance": spec(disturbances=f"disturbances:\n  w: 1\n  {quoted}: 1\n"),
        "input": spec(extra=f"inputs: [{quoted}]\n"),
        "constant": spec(head=f"treeringc: 1\nname: demo\nconstants: {{{quoted}: 1}}\n"),
    }[kind]


@pytest.mark.parametrize("name", ["cos", "sin", "pi", "a__b"])
@pytest.mark.parametrize("kind", ["state", "disturbance", "input", "constant"])
def test_reserved_names_are_refused_for_every_kind_of_name(name, kind):
    with pytest.raises(SpecError, match=f"{kind} name '{name}' is "):
        load(_declaring(kind, name))


@pytest.mark.parametrize("name", ["lambda", "class", "None", "True", "for", "import"])
def test_python_keywords_are_refused_for_states_only(name):
    with pytest.raises(SpecError, match=f"state name '{name}' is a Python keyword"):
        load(_declaring("state", name))
    for kind in ("disturbance", "input", "constant"):
        load(_declaring(kind, name))


def test_states_without_initial_laws_get_a_note_that_only_point_starts_work(tmp_path, monkeypatch):
    (note,) = load(spec()).notes
    assert note.startswith("spec.yaml:4:3: note: no initial law for x: the generated code starts only from points")
    assert load(spec(extra="initial: {x: 0}\n")).notes == ()
    monkeypatch.chdir(tmp_path)
    (tmp_path / "spec.yaml").write_text(spec())
    result = CliRunner().invoke(main, ["compile", "spec.yaml", "-o", "out"])
    assert result.exit_code == 0 and result.stderr.startswith(note + "\ntreeringc: wrote out/")
    quiet = CliRunner().invoke(main, ["compile", "spec.yaml", "-o", "out", "-q", "--force"])
    assert quiet.exit_code == 0 and quiet.stderr == note + "\n"
    (tmp_path / "bad.yaml").write_text(spec(states="states:\n  x: x + z\n"))
    failed = CliRunner().invoke(main, ["compile", "spec.yaml", "bad.yaml", "-o", "out2"])
    assert failed.exit_code == 2 and "note:" not in failed.stderr.split("error:")[0]


def test_max_exponent_limit_is_64_by_default_and_can_be_raised(tmp_path, monkeypatch):
    load(spec(states="states:\n  x: x^64 + w\n"))
    with pytest.raises(SpecError, match="larger than the limit of 64"):
        load(spec(states="states:\n  x: x^65 + w\n"))
    load(spec(states="states:\n  x: x^65 + w\n"), Limits(max_exponent=65))
    monkeypatch.chdir(tmp_path)
    (tmp_path / "spec.yaml").write_text(spec(states="states:\n  x: 2^70*x + w\n"))
    assert CliRunner().invoke(main, ["basis", "spec.yaml"]).exit_code == 2
    result = CliRunner().invoke(main, ["basis", "spec.yaml", "--max-exponent", "70"])
    assert result.exit_code == 0, result.output


def test_unused_input_is_a_warning_and_compilation_goes_on(tmp_path, monkeypatch):
    text = spec(extra="inputs: [u]\n")
    assert "spec.yaml:8:10: warning: input 'u' is never used" in load(text).warnings
    monkeypatch.chdir(tmp_path)
    (tmp_path / "spec.yaml").write_text(text)
    result = CliRunner().invoke(main, ["compile", "spec.yaml", "-o", "out"])
    assert result.exit_code == 0
    assert "spec.yaml:8:10: warning: input 'u' is never used" in result.output
    assert (tmp_path / "out" / "demo.py").exists()


def test_independent_problems_are_reported_together_in_file_order():
    text = spec(states="states:\n  x: x + z\n  y: y + q\n", disturbances="disturbances:\n  w: {dist: normal, std: 0}\n",
                moments="moments: [x, v]\n")
    with pytest.raises(TreeringcError) as info:
        load(text)
    locations = [(d.location.line, d.location.col) for d in info.value.diagnostics]
    assert locations == [(4, 10), (5, 10), (7, 26), (8, 14)]
    assert [d.message.split(" in ")[0] for d in info.value.diagnostics[:2]] == ["undeclared name 'z'",
                                                                              "undeclared name 'q'"]


def test_errors_before_every_name_is_known_stop_the_loader():
    """An undeclarable name makes every later 'undeclared name' doubtful, so nothing more is reported."""
    with pytest.raises(SpecError) as info:
        load(spec(states="states:\n  x: x + a__b\n  a__b: x\n"))
    assert len(info.value.diagnostics) == 1 and "'a__b' is reserved" in info.value.format()


# --- descriptions in generated code -----------------------------------------------------------------------

HOSTILE_DESCRIPTION = ('ends a C comment */ and opens /* one; """ closes a docstring; C:\\Newton \\x41 \\u0041;'
                       ' bidi \u202egnp.exe\u202c; line\u2028separator; escape \x1b[2J; trailing backslash \\')


def test_hostile_description_is_made_safe_in_comments_and_docstrings(tmp_path):
    lines = comment_lines(HOSTILE_DESCRIPTION, 60)
    assert not any(ch in "".join(lines) for ch in "\u202e\u202c\u2028\x1b")
    in_c = [c_comment(line) for line in lines]
    assert not any("*/" in line or "/*" in line or "??" in line or line.endswith("\\") for line in in_c)
    assert not any('"' in line.replace('\\"', "") for line in map(py_doc, lines))
    description = "description: " + _yaml_double_quoted(HOSTILE_DESCRIPTION) + "\n"
    module = import_generated(system_of(spec(head="treeringc: 1\nname: demo\n" + description)), tmp_path)
    assert "C:\\Newton \\x41 \\u0041" in module.__doc__      # backslashes survive, escaped
    assert not any(ch in module.__doc__ for ch in "\u202e\u202c\u2028\x1b")


def _yaml_double_quoted(text: str) -> str:
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif not ch.isprintable() or ord(ch) > 0x7e:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def test_error_messages_escape_terminal_control_characters():
    with pytest.raises(SpecError) as info:
        load(spec(extra='"mom\\u001b[2Jent": [x]\n'))
    assert "\x1b" not in info.value.format()
    assert "mom\\u001b[2Jent" in info.value.format()


def test_state_names_equal_to_generated_identifiers_do_not_clash(tmp_path):
    """Generated code names everything by index (m0, a0, f0) and never uses a user name as an identifier,
    so states named like its locals still give E[s_t] = t for s_{t+1} = s_t + w, w ~ N(1, 1), s_0 = 0."""
    names = ["m", "u", "out", "batch", "step", "m0", "a0", "f0", "INDEX", "MOMENTS", "point", "factors", "t",
             "trajectory", "value", "propagate", "covariance", "mean"]
    states = "states:\n" + "".join(f"  {n}: {n} + w\n" for n in names)
    text = spec(states=states, disturbances="disturbances:\n  w: {dist: normal, mean: 1, std: 1}\n",
                moments="moments: [" + ", ".join(names) + ", m*u]\n",
                extra="initial: {" + ", ".join(f"{n}: 0" for n in names) + "}\n"
                      "dependent: [[" + ", ".join(names) + "]]\n")
    module = import_generated(system_of(text), tmp_path)
    trajectory = module.propagate(module.initial_moments(point=0.0, m=0.0), steps=3)
    for name in names:
        np.testing.assert_allclose(trajectory[:, module.INDEX[name]], np.arange(4.0), atol=1e-12)
    # m and u share the disturbance: E[m u] = E[m^2] = Var + mean^2 = t + t^2
    np.testing.assert_allclose(trajectory[:, module.INDEX["m*u"]], np.arange(4.0) + np.arange(4.0) ** 2, atol=1e-12)


@pytest.mark.parametrize("name", ["states", "params"])
def test_states_named_like_the_start_functions_keywords_are_refused(name):
    """initial_moments(*, params=None, **point) and initial_moments_gaussian(mean, cov, /, states=None, *,
    params=None, **point) take states as keywords: a state of one of their keyword names could not be passed."""
    with pytest.raises(SpecError, match=f"state name '{name}' is a keyword argument of the generated "
                                        "initial_moments"):
        load(_declaring("state", name))
    for kind in ("disturbance", "input", "constant"):
        load(_declaring(kind, name))
