"""Every module docstring with an example runs it (the examples are doctests): a newcomer's first
copy-paste works, and an example that drifts from the code fails here."""

from __future__ import annotations

import ast
import doctest
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _modules_with_examples() -> list[str]:
    out = []
    for f in sorted((ROOT / "src").glob("*/*/**/*.py")):
        doc = ast.get_docstring(ast.parse(f.read_text())) or ""
        if ">>>" in doc:
            parts = f.relative_to(ROOT / "src").with_suffix("").parts[1:]
            out.append(".".join(p for p in parts if p != "__init__"))
    return out


MODULES = _modules_with_examples()


def test_the_examples_that_must_run_are_doctests():
    assert {
        "suppressor_node.gym_wrapper",
        "suppressor_node.conditions",
        "planar_quad_eval.protocols.common",
    } <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_module_examples_run(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0, result
