"""Every public module declares __all__, and every name in it exists."""

import importlib
import pkgutil

import pytest

import bridge
import codes

MODULES = sorted(
    m.name
    for pkg in (codes, bridge)
    for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + ".")
    if not m.name.split(".")[-1].startswith("_") or m.name.endswith("__init__")
) + ["codes", "bridge"]


@pytest.mark.parametrize("name", MODULES)
def test_module_declares_all_and_its_names_exist(name):
    mod = importlib.import_module(name)
    if name.endswith("__main__"):
        return
    assert hasattr(mod, "__all__"), f"{name} has no __all__"
    for n in mod.__all__:
        assert hasattr(mod, n), f"{name}.__all__ lists missing {n}"
