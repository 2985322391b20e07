"""The README's Python examples: every import they make resolves, and the first one runs."""

from __future__ import annotations

import ast
import importlib
import importlib.util
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def test_the_readme_has_python_examples():
    assert len(_blocks()) >= 2


@pytest.mark.parametrize("index", range(len(_blocks())))
def test_every_import_of_an_example_resolves(index):
    """A name the code no longer has (the example once imported a removed backend) fails
    here, not in a user's first minute."""
    tree = ast.parse(_blocks()[index])
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                importlib.import_module(alias.name)
        elif isinstance(node, ast.ImportFrom) and node.module:
            module = importlib.import_module(node.module)
            for alias in node.names:
                submodule = hasattr(module, "__path__") and importlib.util.find_spec(
                    f"{node.module}.{alias.name}") is not None
                assert hasattr(module, alias.name) or submodule, \
                    f"{node.module} has no {alias.name}"
    compile(tree, f"README block {index}", "exec")


def test_the_python_example_runs_and_learns(capsys):
    block = next(b for b in _blocks() if 'domains.make("reach"' in b)
    exec(compile(block, "README", "exec"), {})
    out = capsys.readouterr().out.strip().splitlines()
    assert out and 0.5 < float(out[-1]) <= 1.0  # the reach plan's success over 500 episodes
