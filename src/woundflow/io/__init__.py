"""Reading and writing the package's data files (CONVENTIONS.md, "Data files")."""

from woundflow.io.datasets import load_dataset, save_dataset
from woundflow.io.files import read_csv_file
from woundflow.io.layers import (
    LAYER_COLUMNS,
    DataFileError,
    read_layer_table,
    validate_layer_table,
    write_layer_table,
)

__all__ = [
    "LAYER_COLUMNS",
    "DataFileError",
    "read_layer_table",
    "validate_layer_table",
    "write_layer_table",
    "load_dataset",
    "save_dataset",
    "read_csv_file",
]
