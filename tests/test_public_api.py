"""The public API is what ``__all__`` says: every module lists its names, and whatever one module
of the package imports from another is public there."""

from __future__ import annotations

import ast
import importlib
import importlib.util
import pkgutil
from pathlib import Path

import pytest

import assistive_arm_gym

PACKAGE_DIR = Path(assistive_arm_gym.__file__).parent
MODULES = sorted(
    m.name for m in pkgutil.walk_packages(assistive_arm_gym.__path__, "assistive_arm_gym.") if not m.name.endswith("__main__")
)


def _source(module: str) -> Path:
    spec = importlib.util.find_spec(module)
    assert spec is not None and spec.origin is not None
    return Path(spec.origin)


def _is_room(module: str) -> bool:
    """A sub-package whose ``__init__`` is its docstring alone: it defines and re-exports nothing."""
    path = _source(module)
    body = ast.parse(path.read_text(encoding="utf-8")).body
    return module != "assistive_arm_gym" and path.name == "__init__.py" and len(body) == 1


@pytest.mark.parametrize("module", ["assistive_arm_gym", *MODULES])
def test_every_module_lists_names_that_exist(module):
    mod = importlib.import_module(module)
    if _is_room(module):
        assert not hasattr(mod, "__all__"), f"{module} is a room: its __init__ lists no names"
        return
    assert isinstance(getattr(mod, "__all__", None), list), f"{module} has no __all__ list"
    assert len(set(mod.__all__)) == len(mod.__all__), f"{module}.__all__ lists a name twice"
    for name in mod.__all__:
        assert hasattr(mod, name), f"{module}.__all__ lists {name!r}, which it does not define"


def _imports(module: str):
    """(line, target module, name) for every ``from assistive_arm_gym.x import name`` (or its
    relative spelling) inside ``module``."""
    path = _source(module)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(node, ast.ImportFrom):
            continue
        base = importlib.util.resolve_name("." * node.level + (node.module or ""), package) if node.level else node.module
        if base is not None and (base == "assistive_arm_gym" or base.startswith("assistive_arm_gym.")):
            for alias in node.names:
                yield node.lineno, base, alias.name


def test_the_import_scan_sees_the_package_imports():
    seen = {target for m in MODULES for _, target, _ in _imports(m)}
    assert {"assistive_arm_gym.sim.arm", "assistive_arm_gym.policies.network", "assistive_arm_gym.rundir.files"} <= seen


@pytest.mark.parametrize("module", ["assistive_arm_gym", *MODULES])
def test_names_imported_across_modules_are_public(module):
    for line, target, name in _imports(module):
        mod = importlib.import_module(target)
        if hasattr(mod, "__path__") and importlib.util.find_spec(f"{target}.{name}") is not None:
            continue  # a submodule, not a name
        public = mod.__all__
        assert name in public, f"{module}:{line} imports {name!r} from {target}, whose __all__ does not list it"
