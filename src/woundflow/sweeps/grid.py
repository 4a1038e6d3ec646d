"""Sweep points: parse ``beta=0:0.05:0.005`` / ``eta=10,20,50``, build grids and point keys.

Values are parsed with decimal arithmetic, so ``0:0.05:0.005`` gives exactly the floats
``0.0, 0.005, ..., 0.03, ...`` that ``float("0.03")`` gives: a grid then contains the
presets' values exactly (appendix `Sec.Fitting`, tables `tab:fiber-reinforcement`,
`tab:no-fiber-reinforcement`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import warnings
from collections.abc import Mapping, Sequence
from decimal import Decimal, InvalidOperation
from typing import Any

import numpy as np
import pandas as pd

from woundflow.errors import DataFileError, ParameterError
from woundflow.io.files import numeric_column
from woundflow.params import PARAMETER_NAMES, Params, split_name

__all__ = [
    "parse_values",
    "parse_axis",
    "parse_axes",
    "grid_table",
    "full_points",
    "check_points_table",
    "point_key",
    "params_dict",
    "MODEL_PARAMETERS",
    "OPTIONAL_PARAMETERS",
    "AXIS_PARAMETERS",
]

#: Parameters that a point carries only when they differ from these defaults (so that the
#: keys of points of the paper's model, and the stores holding them, stay what they were).
OPTIONAL_PARAMETERS: dict[str, Any] = {"closure_radius": None, "fiber_law": "paper", "border_tension": 0.0}
#: Parameter columns written to result tables (the optional ones only when set).
MODEL_PARAMETERS: tuple[str, ...] = tuple(n for n in PARAMETER_NAMES if n not in OPTIONAL_PARAMETERS)
#: Parameters a sweep axis may vary (numbers; fiber_law is set on the base parameters).
AXIS_PARAMETERS: tuple[str, ...] = (*MODEL_PARAMETERS, "border_tension")


def _decimal(text: str, what: str) -> Decimal:
    try:
        value = Decimal(text.strip())
    except InvalidOperation:
        raise ParameterError(f"{what}: {text.strip()!r} is not a number") from None
    if not value.is_finite():
        raise ParameterError(f"{what}: {text.strip()!r} is not a finite number")
    return value


def parse_values(text: str, name: str = "value") -> tuple[float, ...]:
    """Parse ``start:stop:step`` (stop included), ``a,b,c`` or a single number.

    Args:
        text: The value specification.
        name: Parameter name quoted in error messages.

    Returns:
        The values, in the given order (ranges increasing or decreasing with the step sign).

    Raises:
        ParameterError: Malformed text, zero step, step of the wrong sign, or more than
            a million values.
    """
    text = text.strip()
    if not text:
        raise ParameterError(f"{name}: empty value list")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ParameterError(f"{name}: a range is START:STOP:STEP, got {text!r}")
        start, stop, step = (_decimal(p, name) for p in parts)
        if step == 0:
            raise ParameterError(f"{name}: step must not be 0 in {text!r}")
        span = (stop - start) / step
        if span < 0:
            raise ParameterError(f"{name}: step {step} does not go from {start} to {stop}")
        count = int(span.to_integral_value(rounding="ROUND_FLOOR")) + 1
        if count > 1_000_000:
            raise ParameterError(f"{name}: range {text!r} has {count} values (at most 1,000,000)")
        return tuple(float(start + i * step) for i in range(count))
    values = tuple(float(_decimal(p, name)) for p in text.split(","))
    if len(set(values)) != len(values):
        raise ParameterError(f"{name}: repeated value in {text!r}")
    return values


def parse_axis(text: str) -> tuple[str, tuple[float, ...]]:
    """Parse one ``--param`` option, ``NAME=SPEC`` (see :func:`parse_values`)."""
    name, spec = split_name(text, AXIS_PARAMETERS, "NAME=START:STOP:STEP or NAME=A,B,C")
    return name, parse_values(spec, name)


def parse_axes(texts: Sequence[str]) -> dict[str, tuple[float, ...]]:
    """Parse several ``--param`` options into an ordered ``{name: values}`` mapping.

    Raises:
        ParameterError: A parameter is given twice, or an option is malformed.
    """
    axes: dict[str, tuple[float, ...]] = {}
    for text in texts:
        name, values = parse_axis(text)
        if name in axes:
            raise ParameterError(f"parameter {name!r} is swept twice (--param {text!r})")
        axes[name] = values
    return axes


def grid_table(axes: Mapping[str, Sequence[float]]) -> pd.DataFrame:
    """Cartesian product of the axes, one row per point, the last axis varying fastest."""
    if not axes:
        return pd.DataFrame([{}])
    names = list(axes)
    rows = list(itertools.product(*(tuple(float(v) for v in axes[n]) for n in names)))
    return pd.DataFrame(rows, columns=names)


def check_points_table(table: pd.DataFrame, source: str | None = None) -> pd.DataFrame:
    """Check a table of parameter sets (``sweep --points``) and return it as floats.

    Refuses an empty table and a cell that is not a finite number (naming file, row and column),
    and warns about duplicate rows, which are computed once.

    Raises:
        DataFileError: No rows, or a bad cell.
    """
    source = source or table.attrs.get("source", "points")
    if len(table) == 0 or len(table.columns) == 0:
        raise DataFileError(f"{source}: no points (the table has no rows); give one parameter set per row")
    out = pd.DataFrame({c: numeric_column(table, c, source) for c in table.columns})
    out.attrs = dict(table.attrs)
    duplicated = out.duplicated().to_numpy()
    if duplicated.any():
        rows = ", ".join(str(int(r) + 1) for r in np.flatnonzero(duplicated)[:5])
        more = ", ..." if duplicated.sum() > 5 else ""
        warnings.warn(
            f"{source}: {int(duplicated.sum())} duplicate row(s) (row {rows}{more}) repeat an earlier "
            "parameter set; each set is computed once",
            UserWarning,
            stacklevel=2,
        )
    return out


#: Parameters whose validity does not depend on the others' values (no check of :class:`Params` relates them).
_FIELD_CHECKED = ("beta", "zeta", "eta", "k_h", "gamma", "mu")


def full_points(base: Params, table: pd.DataFrame, source: str = "points") -> list[dict[str, Any]]:
    """Complete each row of ``table`` with the base parameters and validate it.

    Args:
        base: Parameters not in the table.
        table: One row per point, columns named after parameters.
        source: What the table is, quoted in error messages.

    Returns:
        One dict of every model parameter per row, validated by :class:`Params`.

    Raises:
        ParameterError: Unknown column, or a point out of the physical ranges (the
            message names the row and the values).
    """
    unknown = [c for c in table.columns if c not in PARAMETER_NAMES]
    if unknown:
        raise ParameterError(f"{source}: unknown parameter column(s) {', '.join(map(str, unknown))}")
    base_values = base.model_dump()
    rows = table.to_dict("records")
    if set(table.columns) <= set(_FIELD_CHECKED) and len(rows) > 1:
        # Only per-field checks apply to these columns: a row is valid iff each of its values is, so each
        # distinct value is checked once (a paper grid: 36 checks instead of 42,350); an invalid one is
        # reported by the loop below, with its row.
        try:
            for name in table.columns:
                for value in pd.unique(table[name].to_numpy(dtype=float)):
                    Params(**{**base_values, name: float(value)})
        except (ParameterError, ValueError, TypeError):
            pass
        else:
            template = params_dict(base)
            return [{**template, **{k: float(v) for k, v in values.items()}} for values in rows]
    points = []
    for row, values in enumerate(rows):
        merged = {**base_values, **{k: (v if k == "fiber_law" else float(v)) for k, v in values.items()}}
        try:
            params = Params(**merged)
        except ParameterError as exc:
            shown = ", ".join(f"{k}={v:g}" for k, v in values.items())
            raise ParameterError(f"{source}: point {row + 1} ({shown}): {exc}") from None
        points.append(params_dict(params))
    return points


def params_dict(params: Params) -> dict[str, float | str]:
    """The model parameters of ``params`` as a plain dict (:data:`OPTIONAL_PARAMETERS` only when set)."""
    out: dict[str, float | str] = {name: float(getattr(params, name)) for name in MODEL_PARAMETERS}
    for name, default in OPTIONAL_PARAMETERS.items():
        value = getattr(params, name)
        if value != default:
            out[name] = value if isinstance(value, str) else float(value)
    return out


def point_key(point: Mapping[str, Any]) -> str:
    """Stable key of a parameter set: a hash of its canonical JSON (exact float reprs)."""
    canonical = {
        k: (v if isinstance(v, str) else float(v))
        for k, v in sorted(point.items())
        if v is not None and not (isinstance(v, float) and math.isnan(v))
    }
    text = json.dumps(canonical, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:20]
