"""The house rules: rooms rather than a crowded root, modules cut by job rather than squeezed
under a line count, and every module saying what its job is."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import assistive_arm_gym

PACKAGE = Path(assistive_arm_gym.__file__).parent
MODULES = sorted(p for p in PACKAGE.rglob("*.py") if "hyperparams" not in p.parts)
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 100


def _name(path: Path) -> str:
    return str(path.relative_to(PACKAGE.parent))


def test_the_package_root_holds_fewer_than_eight_modules():
    root = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(root) < 8, root


@pytest.mark.parametrize("path", MODULES, ids=_name)
def test_a_module_is_short_says_its_job_and_has_no_long_function(path):
    text = path.read_text(encoding="utf-8")
    lines = text.count("\n") + 1
    assert lines <= MAX_MODULE_LINES, f"{_name(path)}: {lines} lines (the rule: {MAX_MODULE_LINES})"
    tree = ast.parse(text)
    doc = ast.get_docstring(tree)
    assert doc and len(doc.split()) >= 5, f"{_name(path)}: no module docstring saying its job"
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            length = node.end_lineno - node.lineno + 1
            assert length <= MAX_FUNCTION_LINES, f"{_name(path)}:{node.lineno} {node.name}() is {length} lines"
