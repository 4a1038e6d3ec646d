"""The layer-velocity table: what ``fit`` reads and what ``layers``/``tracks`` write.

Long format (CONVENTIONS.md): columns ``layer`` (1 = front), ``time`` (h), ``velocity``
(inward, um/h), optional ``radius`` (um) and ``condition``; other columns are kept.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["LAYER_COLUMNS", "OPTIONAL_LAYER_COLUMNS", "DataFileError", "read_layer_table",
           "validate_layer_table", "write_layer_table"]

LAYER_COLUMNS: tuple[str, ...] = ("layer", "time", "velocity")
OPTIONAL_LAYER_COLUMNS: tuple[str, ...] = ("radius", "condition")


from woundflow.errors import DataFileError
from woundflow.io.files import read_csv_file


def _where(source: str | None) -> str:
    return f"{source}: " if source else ""


def validate_layer_table(table: pd.DataFrame, source: str | None = None) -> pd.DataFrame:
    """Check a layer table and return it with canonical dtypes, sorted by (layer, time).

    Args:
        table: The table to check.
        source: File name (or other origin) quoted in error messages.

    Raises:
        DataFileError: A required column is missing, or a value is NaN, non-numeric,
            a negative time, a layer number < 1 or a negative radius. The message names
            the file, the (1-based data) row and the column.
    """
    where = _where(source)
    missing = [c for c in LAYER_COLUMNS if c not in table.columns]
    if missing:
        raise DataFileError(
            f"{where}missing column(s) {', '.join(missing)}; a layer table needs "
            f"{', '.join(LAYER_COLUMNS)} (optional: {', '.join(OPTIONAL_LAYER_COLUMNS)})"
        )
    if len(table) == 0:
        raise DataFileError(f"{where}the layer table has no rows")
    out = table.copy()
    numeric = [c for c in ("layer", "time", "velocity", "radius") if c in out.columns]
    for column in numeric:
        values = pd.to_numeric(out[column], errors="coerce")
        bad = np.flatnonzero(~np.isfinite(values.to_numpy(dtype=float)))
        if bad.size:
            row = int(bad[0])
            raise DataFileError(
                f"{where}row {row + 1}, column {column!r}: value {table[column].iloc[row]!r} "
                f"is not a finite number ({bad.size} such row(s))"
            )
        out[column] = values.astype(float)
    checks = [
        ("time", out["time"] < 0, "time must be >= 0 h"),
        ("layer", (out["layer"] < 1) | (out["layer"] != np.round(out["layer"])),
         "layer must be an integer >= 1 (1 = front)"),
    ]
    if "radius" in out.columns:
        checks.append(("radius", out["radius"] < 0, "radius must be >= 0 um"))
    for column, mask, rule in checks:
        bad = np.flatnonzero(mask.to_numpy())
        if bad.size:
            row = int(bad[0])
            raise DataFileError(
                f"{where}row {row + 1}, column {column!r}: {rule}, got {table[column].iloc[row]!r}"
            )
    out["layer"] = out["layer"].astype(int)
    keys = ["layer", "time"] + (["condition"] if "condition" in out.columns else [])
    duplicated = out.duplicated(keys)
    if duplicated.any():
        row = int(np.flatnonzero(duplicated.to_numpy())[0])
        raise DataFileError(f"{where}row {row + 1}: duplicate entry for {', '.join(keys)}")
    order = (["condition"] if "condition" in out.columns else []) + ["layer", "time"]
    return out.sort_values(order).reset_index(drop=True)


def read_layer_table(path: str | Path) -> pd.DataFrame:
    """Read and validate a layer-velocity CSV (see :func:`validate_layer_table`)."""
    return validate_layer_table(read_csv_file(path), source=str(path))


def write_layer_table(table: pd.DataFrame, path: str | Path) -> Path:
    """Validate and write a layer table as CSV; returns the path."""
    path = Path(path)
    validate_layer_table(table, source=str(path)).to_csv(path, index=False)
    return path
