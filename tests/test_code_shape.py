"""Shape of the source: no function in src/ longer than 120 lines (issue 9).

Long functions hide state changes and duplicated steps; this keeps the limit true as the
code grows. Lines are counted from the ``def`` (decorators excluded) to the last line of
the body, docstring included.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "woundflow"
MAX_LINES = 120


def function_lengths(root: Path = SRC) -> list[tuple[str, int]]:
    """(``path:line name``, length in lines) of every function and method under ``root``."""
    out = []
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                out.append((f"{path.relative_to(root.parent)}:{node.lineno} {node.name}", length))
    return out


def test_the_counter_sees_functions():
    lengths = dict(function_lengths())
    assert len(lengths) > 100
    key = next(k for k in lengths if k.startswith("woundflow/solvers/base.py") and k.endswith(" simulate"))
    assert 10 < lengths[key] < MAX_LINES


def test_no_function_is_longer_than_120_lines():
    too_long = [f"{name}: {n} lines" for name, n in function_lengths() if n > MAX_LINES]
    if too_long:
        pytest.fail("functions over 120 lines:\n" + "\n".join(too_long))
