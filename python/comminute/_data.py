"""Table data for the fits: a CSV file, a pandas DataFrame, a mapping of columns, or columns
given as keyword arguments, all read by the command line's CSV readers (same column names,
checks and messages)."""

from __future__ import annotations

import csv
import io
import os
from typing import Any, Mapping, Optional, Tuple

Source = Tuple[str, Optional[str], Optional[str]]


def _cell(v: Any) -> str:
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        v = v.item()
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        # repr gives the shortest text that reads back as the same float.
        return repr(v)
    return str(v)


def _is_dataframe(data: Any) -> bool:
    return hasattr(data, "columns") and hasattr(data, "to_dict") and hasattr(data, "iloc")


def csv_text(columns: Mapping[str, Any], label: str) -> str:
    """The CSV text of ``columns`` (name -> sequence of values, all of one length)."""
    names = [str(k) for k in columns]
    values = []
    for k in columns:
        col = columns[k]
        if hasattr(col, "tolist"):
            col = col.tolist()
        elif isinstance(col, (str, bytes)) or not hasattr(col, "__iter__"):
            col = [col]
        values.append(list(col))
    lengths = {len(v) for v in values}
    if len(lengths) > 1:
        sizes = ", ".join(f"{n} has {len(v)}" for n, v in zip(names, values))
        raise ValueError(f"{label}: the columns differ in length ({sizes})")
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(names)
    for row in zip(*values):
        w.writerow([_cell(v) for v in row])
    return out.getvalue()


def table_source(data: Any, columns: Mapping[str, Any]) -> Source:
    """The data of a fit: ``data`` (a path, a DataFrame or a mapping of columns) or, when it is
    ``None``, the keyword ``columns`` that are not ``None``. A DataFrame is labelled
    ``<DataFrame>`` and a mapping ``<data>`` in messages, which name a row as the line it would
    have in a CSV file (the header is line 1, the first row line 2)."""
    given = {k: v for k, v in columns.items() if v is not None}
    if data is not None and given:
        raise ValueError(f"give the data as data= or as columns ({', '.join(given)}), not both")
    if data is None:
        if not given:
            raise ValueError(f"no data: give data= (a CSV file, a DataFrame or a mapping) or the columns {', '.join(columns)}")
        return ("<data>", None, csv_text(given, "<data>"))
    if isinstance(data, (str, os.PathLike)):
        path = os.fspath(data)
        return (str(path), str(path), None)
    if _is_dataframe(data):
        cols = {str(c): data[c] for c in data.columns}
        return ("<DataFrame>", None, csv_text(cols, "<DataFrame>"))
    if isinstance(data, Mapping):
        return ("<data>", None, csv_text(data, "<data>"))
    raise TypeError(f"data must be a path, a pandas DataFrame or a mapping of columns, not {type(data).__name__}")


def optional_table(table: Any) -> Optional[Source]:
    """A table argument that may be ``None``."""
    return None if table is None else table_source(table, {})
