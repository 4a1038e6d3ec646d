"""Opening a user's file with errors that name it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from woundflow.errors import DataFileError

__all__ = ["read_csv_file"]


def read_csv_file(path: str | Path, **read_options: Any) -> pd.DataFrame:
    """``pandas.read_csv`` of a user's file; a missing or unparsable file is a DataFileError.

    Args:
        path: The CSV file.
        **read_options: Passed to :func:`pandas.read_csv`.

    Raises:
        DataFileError: ``"<path>: no such file"`` or ``"<path>: not a readable CSV file (...)"``.
    """
    path = Path(path)
    if not path.exists():
        raise DataFileError(f"{path}: no such file")
    try:
        return pd.read_csv(path, **read_options)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise DataFileError(f"{path}: not a readable CSV file ({exc})") from None
