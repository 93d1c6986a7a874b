"""The suite's own scheduling (tests/conftest.py): HEAVY_FIRST names test modules, and collection puts their
tests first, in its order, keeping every other test's order."""
from __future__ import annotations

from types import SimpleNamespace

import conftest
from conftest import HEAVY_FIRST, ROOT


def test_every_heavy_module_is_a_test_module_named_once():
    assert len(set(HEAVY_FIRST)) == len(HEAVY_FIRST)
    missing = [name for name in HEAVY_FIRST if not (ROOT / "tests" / f"{name}.py").is_file()]
    assert not missing, f"HEAVY_FIRST names no such module: {missing}"


def test_collection_runs_the_heavy_modules_first_in_their_order():
    def item(module, name):
        return SimpleNamespace(module=SimpleNamespace(__name__=module), originalname=name, nodeid=f"{module}::{name}",
                               add_marker=lambda marker: None)

    light = [item("test_a_light_one", "test_first"), item("test_a_light_one", "test_second")]
    heavy = [item(name, "test_it") for name in reversed(HEAVY_FIRST[:3])]
    items = [light[0], *heavy, light[1]]
    conftest.pytest_collection_modifyitems(None, items)
    assert [i.nodeid for i in items] == [f"{name}::test_it" for name in HEAVY_FIRST[:3]] + [i.nodeid for i in light]
