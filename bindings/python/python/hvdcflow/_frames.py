"""DataFrames from the columns the extension module gives (internal).

The extension module hands over each table as its column keys (the CLI's CSV header, from the
crate's column descriptions), one column of plain values per key and a dtype per key; this module
only turns them into pandas objects. A float column may come as the bytes of its float64 values.
"""

from __future__ import annotations

import io
import os

import numpy as np
import pandas as pd

_NULLABLE = {"Int64", "boolean"}


class Table(pd.DataFrame):
    """A result table: a pandas DataFrame whose text form shows every column (wrapped to the
    display width) rather than eliding the middle ones, with 7 decimals (the CLI's text table
    gives n_H and voltages in pu to 7). Anything derived from it (a selection, a
    copy) is a plain DataFrame."""

    @property
    def _constructor(self):
        return pd.DataFrame

    def __repr__(self):
        with pd.option_context("display.max_columns", None, "display.precision", 7):
            return super().__repr__()


def _masked(values, dtype):
    """A nullable pandas array (None: missing), built from its values and mask directly (pd.array
    with a dtype name is ~100 times slower)."""
    mask = np.fromiter((v is None for v in values), dtype=bool, count=len(values))
    if dtype == "Int64":
        data = np.fromiter((0 if v is None else v for v in values), dtype=np.int64, count=len(values))
        return pd.arrays.IntegerArray(data, mask)
    data = np.fromiter((bool(v) for v in values), dtype=bool, count=len(values))
    return pd.arrays.BooleanArray(data, mask)


def _column(values, dtype):
    if isinstance(values, (bytes, bytearray)):
        return np.frombuffer(values, dtype=np.float64).copy()
    if dtype == "float64":
        return np.array(values, dtype=np.float64)
    if dtype == "int64":
        return np.array(values, dtype=np.int64)
    if dtype == "bool":
        return np.array(values, dtype=bool)
    if dtype in _NULLABLE:
        return _masked(values, dtype)
    # Text: an object array (None: missing), as pandas 2 and 3 both keep it.
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out


def _frame(cls, arrays, names, index):
    """A DataFrame of the column arrays, through pandas' array constructor when it has one (twice
    as fast as from a dict), else from a dict."""
    try:
        return cls._from_arrays(arrays, columns=names, index=index, verify_integrity=False)
    except (AttributeError, TypeError):
        return cls(dict(zip(names, arrays)), columns=names, index=index)


def table(keys, columns, dtypes, index):
    """A DataFrame of the columns; `index` (a key or None) becomes its index."""
    arrays = []
    names = []
    idx = None
    for key, values, dtype in zip(keys, columns, dtypes):
        if key == index:
            idx = pd.Index(_column(values, dtype), name=key)
        else:
            arrays.append(_column(values, dtype))
            names.append(key)
    if idx is None:
        idx = pd.RangeIndex(len(arrays[0]) if arrays else 0)
    return _frame(Table, arrays, names, idx)


def read_csv(text, str_columns=()):
    """A study's CSV (the CLI's `--format csv`) as a DataFrame: the same columns, text columns as
    text, empty cells as NaN / None."""
    dtype = {c: str for c in str_columns}
    return pd.read_csv(
        io.StringIO(text), dtype=dtype, keep_default_na=False, na_values=[""], float_precision="round_trip"
    )


def profile_parts(profile):
    """A profile DataFrame as (header names, step labels, row-major float64 bytes)."""
    if not isinstance(profile, pd.DataFrame):
        raise TypeError(
            "profile must be a pandas DataFrame (columns '<element id>.<field>', an optional "
            "'step' column) or a path to a profile CSV file"
        )
    if "step" in profile.columns:
        labels = profile["step"]
        values = profile.drop(columns=["step"])
    else:
        labels = pd.Series(profile.index, index=profile.index)
        values = profile
    headers = [str(c) for c in values.columns]
    try:
        block = np.ascontiguousarray(values.to_numpy(dtype=np.float64, na_value=np.nan))
    except (TypeError, ValueError) as e:
        raise TypeError(f"profile values must be numbers: {e}") from None
    return headers, [str(x) for x in labels], block.tobytes(), labels


def is_path(x):
    return isinstance(x, (str, os.PathLike))


def timeseries_frame(names, columns, dtypes, steps, rows):
    """The time series' output DataFrame (the CLI's CSV columns, in order). `steps`: the input
    DataFrame's step values (kept with their dtype) or None (the labels as text); `rows`: the
    profile row of each result."""
    arrays = [_column(values, dtype) for values, dtype in zip(columns, dtypes)]
    if steps is not None:
        arrays[0] = np.asarray(steps)[np.asarray(rows, dtype=np.int64)]
    return _frame(pd.DataFrame, arrays, list(names), pd.RangeIndex(len(rows)))


__all__ = ["table", "read_csv", "profile_parts", "timeseries_frame", "is_path"]
