"""What ``woundflow fit`` prints: the fitted parameters with their uncertainties, as a table."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["fit_table", "written_files"]

#: Files a fit folder may hold, in the order they are listed.
FIT_FILES = ("fit.json", "grid.csv", "fit.png", "landscape.png", "profiles.csv", "profiles.png")


def _number(value: Any, digits: int = 4) -> str:
    try:
        value = float(value)
    except (TypeError, ValueError):
        return "-"
    return f"{value:.{digits}g}" if math.isfinite(value) else "-"


def fit_table(summary: Mapping[str, Any]) -> str:
    """A plain-text table of a fit summary (the content of ``fit.json``).

    One row per free parameter: the grid's best value, the refined value, its standard error
    (Gauss-Newton) and, when profiles were computed, the likelihood interval and whether the
    parameter is identifiable; then the errors and the goodness of fit.
    """
    free = list(summary.get("free_parameters") or [])
    grid = (summary.get("grid_best") or {}).get("params", {})
    refined = (summary.get("refined_best") or {}).get("params", {})
    errors = (summary.get("uncertainty") or {}).get("standard_errors", {})
    intervals = summary.get("intervals") or {}
    rows = [("parameter", "grid best", "refined", "std. error", "interval", "identifiable")]
    for name in free:
        interval = intervals.get(name) or {}
        span = (
            (
                f"[{_number(interval.get('lower'))}, {_number(interval.get('upper'))}] "
                f"({_number(100 * float(interval.get('level', 0.95)), 3)} %)"
            )
            if interval
            else "-"
        )
        flag = interval.get("identifiable")
        identifiable = "-" if flag is None else ("yes" if flag else "no")
        rows.append(
            (
                name,
                _number(grid.get(name)),
                _number(refined.get(name)),
                _number(errors.get(name), 2),
                span,
                identifiable,
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=False)).rstrip() for row in rows]
    lines.insert(1, "  ".join("-" * width for width in widths))
    grid_error = (summary.get("grid_best") or {}).get("error")
    refined_error = (summary.get("refined_best") or {}).get("error")
    lines.append(
        f"error (paper's sqrt of the summed squares, um/h): grid {_number(grid_error)}, "
        f"refined {_number(refined_error)}"
    )
    likelihood = summary.get("likelihood") or {}
    if likelihood:
        lines.append(
            f"likelihood: weights {likelihood.get('weights', '-')}, chi2/dof "
            f"{_number(likelihood.get('chi2_per_dof'), 3)} ({likelihood.get('dof', '-')} dof)"
        )
    return "\n".join(lines)


def written_files(out: str | Path) -> str:
    """The ``written:`` line: every file of :data:`FIT_FILES` that the fit folder holds."""
    out = Path(out)
    present = [str(out / name) for name in FIT_FILES if (out / name).exists()]
    return "written: " + ", ".join(present)
