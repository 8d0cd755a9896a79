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


try:  # pandas' block manager, to make a small table in one step (pandas 2 and 3)
    from pandas._libs.internals import BlockPlacement as _Placement
    from pandas.core.internals.blocks import new_block as _new_block
    from pandas.core.internals.managers import BlockManager as _Manager

    _BLOCKS = hasattr(pd.DataFrame, "_from_mgr")
except ImportError:  # pragma: no cover - other pandas versions take the general path
    _BLOCKS = False

_NUMPY = {"float64": np.float64, "int64": np.int64, "bool": bool}


def _blocks_frame(cls, data, names, idx):
    """The table as pandas' blocks made directly: one 2-D block per numpy dtype and one per
    nullable column (pandas would otherwise form and consolidate them column by column, which is
    most of the cost of a small table). `data`: (values, dtype) per column."""
    n = len(idx)
    groups = {}
    blocks = []
    for pos, (values, dtype) in enumerate(data):
        if dtype in _NULLABLE:
            blocks.append(_new_block(_masked(values, dtype), _Placement(slice(pos, pos + 1)), ndim=2))
        else:
            groups.setdefault(dtype, []).append(pos)
    for dtype, where in groups.items():
        if dtype in _NUMPY:
            block = np.array([data[pos][0] for pos in where], dtype=_NUMPY[dtype]).reshape(len(where), n)
        else:
            block = np.empty((len(where), n), dtype=object)
            for row, pos in enumerate(where):
                block[row, :] = data[pos][0]
        blocks.append(_new_block(block, _Placement(np.array(where, dtype=np.intp)), ndim=2))
    mgr = _Manager(tuple(blocks), [_index(tuple(names), None, None), idx], verify_integrity=False)
    return cls._from_mgr(mgr, axes=mgr.axes)


_INDEXES = {}


def _index(values, name, dtype):
    """An Index of `values` (a tuple): a view of one made once for the tables that have the same
    (pandas takes ~50 µs to make an Index, more than a small table's data). At most 256 are
    kept."""
    key = (values, name, dtype)
    idx = _INDEXES.get(key)
    if idx is None:
        if len(_INDEXES) >= 256:
            _INDEXES.clear()
        if dtype is None:  # text: pandas' own inference (object in pandas 2, str in pandas 3)
            idx = pd.Index(list(values), name=name)
        else:
            idx = pd.Index(np.array(values, dtype=dtype), name=name)
        _INDEXES[key] = idx
    # A view per table, so that renaming one table's index leaves the others alone.
    view = getattr(idx, "_view", None)
    return view() if view is not None else idx.copy()


def table(keys, columns, dtypes, index, fast=True):
    """A DataFrame of the columns; `index` (a key or None) becomes its index. `fast=False` takes
    pandas' general constructor (the tests check that both give the same frame)."""
    data = []
    names = []
    idx = None
    for key, values, dtype in zip(keys, columns, dtypes):
        if key == index:
            idx = _index(tuple(values), key, None if dtype == "str" else _NUMPY[dtype])
        else:
            data.append((values, dtype))
            names.append(key)
    if idx is None:
        idx = pd.RangeIndex(len(data[0][0]) if data else 0)
    if fast and _BLOCKS:
        try:
            return _blocks_frame(Table, data, names, idx)
        except Exception:  # noqa: BLE001 - an internals mismatch: the general path below
            pass
    return _frame(Table, [_column(v, d) for v, d in data], names, idx)


# Reading back a number the crate wrote with Rust's `{}` (shortest round trip) gives the same
# float64: pandas 3's parser does so by default, pandas 2's with float_precision="round_trip".
EXACT_FLOATS = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}


def read_csv(text, str_columns=()):
    """A study's CSV (the CLI's `--format csv`) as a DataFrame: the same columns, text columns as
    text, empty cells as NaN / None."""
    dtype = {c: str for c in str_columns}
    return pd.read_csv(
        io.StringIO(text), dtype=dtype, keep_default_na=False, na_values=[""], **EXACT_FLOATS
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
