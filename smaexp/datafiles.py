"""Reading tabular data files (CSV, Parquet, MATLAB .mat) with clear errors.

Used for reference tables and for importing recorded hardware runs. Returns a pandas
DataFrame of float columns; every failure is a :class:`~smaexp.errors.DataFileError` naming the
file (and the column or line where it can).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import DataFileError

SUFFIXES = {".csv": "csv", ".txt": "csv", ".tsv": "csv", ".parquet": "parquet", ".pq": "parquet",
            ".mat": "mat"}


def read_table(path: str | Path) -> pd.DataFrame:
    p = Path(path)
    if not p.exists():
        raise DataFileError("file not found", file=str(p))
    if p.is_dir():
        raise DataFileError("is a folder, expected a data file", file=str(p))
    fmt = SUFFIXES.get(p.suffix.lower())
    if fmt is None:
        raise DataFileError(f"unknown file type '{p.suffix}' (expected one of: "
                            + ", ".join(sorted(SUFFIXES)) + ")", file=str(p))
    try:
        if fmt == "csv":
            df = _read_csv(p)
        elif fmt == "parquet":
            df = pd.read_parquet(p)
        else:
            df = _read_mat(p)
    except DataFileError:
        raise
    except PermissionError:
        raise DataFileError("permission denied", file=str(p)) from None
    except Exception as exc:  # parsers raise many kinds; all mean "malformed"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DataFileError(f"cannot read {fmt} file ({first})", file=str(p)) from None
    if df.shape[0] == 0:
        raise DataFileError("file holds no rows", file=str(p))
    return df


def _sniff_separator(p: Path) -> str:
    """The column separator, guessed from the first lines (comma, semicolon, tab, spaces)."""
    with open(p, "r", encoding="utf-8", errors="replace") as f:
        head = [line for line in (f.readline() for _ in range(50)) if line.strip() and not line.startswith("#")]
    if not head:
        raise DataFileError("file is empty (no header line)", file=str(p))
    sample = "".join(head)
    for sep in ("\t", ";", ","):
        if sep in head[0]:
            return sep
    try:
        return csv.Sniffer().sniff(sample, delimiters=",;\t ").delimiter
    except csv.Error:
        return ","


def _read_csv(p: Path) -> pd.DataFrame:
    sep = "\t" if p.suffix.lower() == ".tsv" else _sniff_separator(p)
    if sep == " ":
        df = pd.read_csv(p, sep=r"\s+", engine="python", comment="#")
    else:
        df = pd.read_csv(p, sep=sep, engine="c", comment="#", skipinitialspace=True)
    df.columns = [str(c).strip() for c in df.columns]
    for col in df.columns:
        if df[col].dtype == object or str(df[col].dtype).startswith("str"):
            num = pd.to_numeric(df[col], errors="coerce")
            bad = num.isna() & df[col].notna()
            if bad.any():
                row = int(np.flatnonzero(bad.to_numpy())[0])
                raise DataFileError(f"column '{col}' has a non-numeric value {df[col].iloc[row]!r}",
                                    file=str(p), line=row + 2)
            df[col] = num
    return df


def _read_mat(p: Path) -> pd.DataFrame:
    from scipy.io import loadmat

    mat = loadmat(p, squeeze_me=True)
    cols = {}
    for key, val in mat.items():
        if key.startswith("__"):
            continue
        arr = np.asarray(val)
        if arr.dtype.kind in "fiu" and arr.ndim == 1:
            cols[key] = arr.astype(np.float64)
        elif arr.dtype.kind in "fiu" and arr.ndim == 2 and min(arr.shape) > 1:
            for j in range(arr.shape[1]):
                cols[f"{key}_{j}"] = arr[:, j].astype(np.float64)
    if not cols:
        raise DataFileError("no numeric vectors in the .mat file", file=str(p))
    lengths = {len(v) for v in cols.values()}
    if len(lengths) != 1:
        n = max(lengths, key=lambda L: sum(len(v) == L for v in cols.values()))
        cols = {k: v for k, v in cols.items() if len(v) == n}
    return pd.DataFrame(cols)


def column(df: pd.DataFrame, name: str, path: str | Path) -> np.ndarray:
    if name not in df.columns:
        from .spec.errors_map import suggest
        raise DataFileError(f"has no column '{name}'{suggest(name, df.columns)}; columns: "
                            + ", ".join(map(str, df.columns)), file=str(path))
    return df[name].to_numpy(dtype=np.float64)
