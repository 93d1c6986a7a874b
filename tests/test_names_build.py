"""Reserve only what can clash (treeringc/frontend/names.py): every name drawn from C, C++, Python and math.h that the
rules accept works as a state, input, disturbance or constant in every target. Each spec below uses a batch
of such names; its Python module is imported and checked against the exact means, and its C and C++ outputs
are compiled warning-free (C into an object, C++ as a translation unit)."""
from __future__ import annotations

import subprocess

import pytest

from c_harness import C_FLAGS, CXX_FLAGS, compiler, write_generated
from conftest import import_generated, system_of
from treeringc.frontend import names
from treeringc.errors import SpecError

POOL = sorted(names.C_KEYWORDS | names.CPP_KEYWORDS | names.LIBC_NAMES | names.PYTHON_NAMES_FIXED
              | names.GENERATED_NAMES | names.PYTHON_KEYWORDS | set(sorted(names.CXX_GLOBAL_NAMES)[::7])
              | {"y1", "y2", "len", "lambda", "time", "double_t", "linux", "unix", "i386", "NULL", "EOF",
                 "M_PI", "printf", "main", "std", "self", "cls", "out", "step", "m", "u", "m0", "a0"})


def _accepted(kind: str):
    seen, chosen = set(), []
    for name in POOL:
        if names._IDENTIFIER.match(name) and len(name) <= names.MAX_NAME_LENGTH and \
                names.reserved_reason(name, kind) is None and name.lower() not in seen:
            seen.add(name.lower())
            chosen.append(name)
    return chosen


STATES = _accepted("state")
# names a state may not take (Python keywords) but every other kind may
KEYWORDS = [n for n in _accepted("constant") if n.lower() not in {s.lower() for s in STATES}]
BATCH = 40
CHUNKS = [STATES[i:i + BATCH] for i in range(0, len(STATES), BATCH)]
# batch k: the states of chunk k; as constants, inputs and disturbances 9 names of the next chunk (a name
# is never two things in one spec) and 3 keywords, so every kind meets C, C++, Python and math.h names
BATCHES = [(chunk, CHUNKS[(k + 1) % len(CHUNKS)][:9] + [KEYWORDS[(3 * k + j) % len(KEYWORDS)] for j in range(3)])
           for k, chunk in enumerate(CHUNKS)]
OTHERS = sorted({name for _, others in BATCHES for name in others})


def _spec(states, others, index):
    constants, inputs, disturbances = others[0::3], others[1::3], others[2::3]
    lines = [f"treeringc: 1\nname: names{index}\n", "constants: {" + ", ".join(f'"{c}": {k + 2}' for k, c in enumerate(constants)) + "}\n",
             "inputs: [" + ", ".join(f'"{u}"' for u in inputs) + "]\n", "states:\n"]
    expected = {}
    for k, s in enumerate(states):
        c, u, d = constants[k % len(constants)], inputs[k % len(inputs)], disturbances[k % len(disturbances)]
        lines.append(f'  "{s}": {s} + {c}*{u} + {d}\n')
        expected[s] = (constants.index(c) + 2) * 1.0 + 1.0        # per step, with every input 1 and E[d] = 1
    lines.append("disturbances:\n" + "".join(f'  "{d}": {{dist: normal, mean: 1, std: 1}}\n' for d in disturbances))
    lines.append("initial: {" + ", ".join(f'"{s}": 0' for s in states) + "}\n")
    lines.append("moments: [" + ", ".join(states) + "]\n")
    return "".join(lines), inputs, expected


def test_the_pool_covers_the_names_the_issue_names():
    accepted = set(STATES) | set(KEYWORDS)
    assert {"y1", "len", "lambda", "time", "printf", "int", "class", "np", "double_t", "linux"} <= accepted
    assert "lambda" not in STATES and "lambda" in KEYWORDS    # a state cannot be a Python keyword
    assert len(STATES) > 300 and len(OTHERS) > 100


@pytest.mark.parametrize("index", range(len(BATCHES)))
def test_accepted_names_build_and_run_in_every_target(tmp_path, index):
    states, others = BATCHES[index]
    text, inputs, expected = _spec(states, others, index)
    try:
        system = system_of(text)
    except SpecError as exc:
        raise AssertionError(exc.format()) from None
    module = import_generated(system, tmp_path)
    steps = 3
    trajectory = module.propagate(module.initial_moments(), steps=steps, inputs=[[1.0] * len(inputs)] * steps)
    for name, per_step in expected.items():
        assert trajectory[-1, module.INDEX[name]] == pytest.approx(steps * per_step, abs=1e-9), name
    if compiler("cc"):
        write_generated(system, "c", tmp_path / "c")
        subprocess.run([compiler("cc"), *C_FLAGS, "-c", str(tmp_path / "c" / f"names{index}.c"), "-o",
                        str(tmp_path / "c.o")], check=True)
    if compiler("c++"):
        write_generated(system, "cpp", tmp_path / "cpp")
        (tmp_path / "use.cpp").write_text(f'#include "names{index}.hpp"\nint main() {{ double m[names{index}::kNumMoments]; '
                                          f"names{index}::initial_moments<double>(nullptr, m); return 0; }}\n")
        subprocess.run([compiler("c++"), *CXX_FLAGS, "-I", str(tmp_path / "cpp"), "-c", str(tmp_path / "use.cpp"),
                        "-o", str(tmp_path / "use.o")], check=True)


def test_every_keyword_is_accepted_as_every_non_state_kind():
    for name in KEYWORDS:
        for kind in ("constant", "input", "disturbance"):
            names.check_identifier(name, None, kind)
