"""Manifests: ``samples.csv`` (one row per capture) and ``measurements.csv`` (manual repeats)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

from sunkit.errors import DataFileError, ManifestError

__all__ = [
    "REQUIRED_SAMPLE_COLUMNS",
    "PATH_COLUMNS",
    "VIEWS",
    "SPLITS",
    "TRAITS",
    "read_samples",
    "write_samples",
    "read_measurements",
]

REQUIRED_SAMPLE_COLUMNS = ("plant_id", "view", "color", "depth", "intrinsics")
PATH_COLUMNS = ("color", "depth", "intrinsics", "labels")
VIEWS = ("front", "side")
SPLITS = ("train", "val", "test")
TRAITS = ("diameter", "thickness")


def _read_csv(path: Path, what: str) -> pd.DataFrame:
    if not path.is_file():
        raise DataFileError(f"{path}: {what} not found")
    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise ManifestError(f"{path}: not a readable CSV ({str(e).strip().splitlines()[0]})") from None
    df.columns = [str(c).strip() for c in df.columns]
    return df.apply(lambda s: s.str.strip())


def _row_problems(df: pd.DataFrame) -> list[str]:
    problems = [""] * len(df)
    seen: dict[tuple[str, ...], int] = {}
    frames = df["frame"].tolist() if "frame" in df.columns else [""] * len(df)
    for i, r in enumerate(df.itertuples(index=False)):
        row = i + 1
        msg = ""
        if not r.plant_id:
            msg = "plant_id is blank"
        elif r.view not in VIEWS:
            msg = f"view must be one of {', '.join(VIEWS)}, got {r.view!r}"
        elif any(not getattr(r, c) for c in ("color", "depth", "intrinsics")):
            blank = [c for c in ("color", "depth", "intrinsics") if not getattr(r, c)]
            msg = f"required path column(s) blank: {', '.join(blank)}"
        elif "split" in df.columns and r.split and r.split not in SPLITS:
            msg = f"split must be one of {', '.join(SPLITS)} or blank, got {r.split!r}"
        elif frames[i] and not frames[i].isdigit():
            msg = f"frame must be a non-negative integer or blank, got {frames[i]!r}"
        else:
            key = (r.plant_id, r.view, frames[i])
            if key in seen:
                what = "(plant_id, view)" if not frames[i] else "(plant_id, view, frame)"
                msg = f"duplicate {what} = ({', '.join(k for k in key if k)}); first at row {seen[key]}"
            else:
                seen[key] = row
        problems[i] = msg
    return problems


def read_samples(csv_path: str | Path, *, strict: bool = True) -> pd.DataFrame:
    """Read and validate a ``samples.csv`` manifest.

    Parameters
    ----------
    csv_path : path
        The manifest; its paths are relative to its own folder (absolute paths are kept).
    strict : bool
        When True the first row-level problem raises :class:`ManifestError` naming the file and the
        row; when False row problems are written to a ``row_error`` column ('' for good rows) so a
        batch can fail those rows and keep going.

    Returns
    -------
    pandas.DataFrame
        Columns ``row`` (1-based data row in the CSV), ``plant_id``, ``view``, ``color``, ``depth``,
        ``intrinsics``, ``labels`` ('' when blank), ``split`` ('' when blank), then any extra columns
        unchanged, plus ``row_error`` when ``strict`` is False. Paths are absolute strings.
        A row is one capture: ``(plant_id, view)`` is unique, or ``(plant_id, view, frame)`` when
        the optional ``frame`` column (a non-negative integer, or blank) holds several frames of one
        plant and view (repeats, measured separately and combined per view).

    Raises
    ------
    DataFileError
        The manifest does not exist.
    ManifestError
        A required column is missing, the CSV is unreadable, or (strict) a row is invalid.
    """
    path = Path(csv_path)
    df = _read_csv(path, "samples manifest")
    missing = [c for c in REQUIRED_SAMPLE_COLUMNS if c not in df.columns]
    if missing:
        raise ManifestError(
            f"{path}: missing required column(s) {', '.join(missing)}; "
            f"expected at least {', '.join(REQUIRED_SAMPLE_COLUMNS)}"
        )
    for c in ("labels", "split"):
        if c not in df.columns:
            df[c] = ""
    base = path.resolve().parent
    for c in PATH_COLUMNS:
        df[c] = [os.path.normpath(base / p) if p and not os.path.isabs(p) else p for p in df[c]]
    problems = _row_problems(df)
    if strict:
        for i, msg in enumerate(problems):
            if msg:
                raise ManifestError(f"{path}, row {i + 1}: {msg}")
    front = ["row", *REQUIRED_SAMPLE_COLUMNS, "labels", "split"]
    df.insert(0, "row", np.arange(1, len(df) + 1))
    df = df[front + [c for c in df.columns if c not in front]]
    if not strict:
        df["row_error"] = problems
    return df.reset_index(drop=True)


def write_samples(df: pd.DataFrame, csv_path: str | Path) -> None:
    """Write a manifest with its paths relative to the CSV's folder (``row``/``row_error`` dropped)."""
    path = Path(csv_path)
    base = path.resolve().parent
    out = df.drop(columns=[c for c in ("row", "row_error") if c in df.columns]).copy()
    for c in PATH_COLUMNS:
        if c in out.columns:
            out[c] = [
                Path(os.path.relpath(Path(p).resolve(), base)).as_posix() if p else "" for p in out[c].astype(str)
            ]
    out.to_csv(path, index=False, lineterminator="\n")


_TRAIT_RE = {t: re.compile(rf"^{t}_mm(?:_(\d+))?$") for t in TRAITS}


def read_measurements(csv_path: str | Path) -> pd.DataFrame:
    """Read manual reference measurements and average the repeats per plant.

    Accepts ``diameter_mm_1, diameter_mm_2, ...`` (repeats) or a single ``diameter_mm`` column, and
    likewise for ``thickness``; blank cells are missing values.

    Returns
    -------
    pandas.DataFrame
        One row per plant: ``plant_id``, ``diameter_mm``, ``thickness_mm`` (means of the repeats, mm),
        ``diameter_sd_mm``, ``thickness_sd_mm`` (sample standard deviation, NaN with < 2 repeats),
        ``diameter_n``, ``thickness_n`` (number of repeats present).
    """
    path = Path(csv_path)
    df = _read_csv(path, "measurements file")
    if "plant_id" not in df.columns:
        raise ManifestError(f"{path}: missing required column plant_id")
    cols = {t: [c for c in df.columns if _TRAIT_RE[t].match(c)] for t in TRAITS}
    if not any(cols.values()):
        raise ManifestError(
            f"{path}: no trait columns; expected diameter_mm[_1, _2, ...] and/or thickness_mm[_1, ...]"
        )
    dup = df["plant_id"][df["plant_id"].duplicated()]
    if len(dup):
        raise ManifestError(f"{path}, row {int(dup.index[0]) + 1}: duplicate plant_id {dup.iloc[0]!r}")
    out = pd.DataFrame({"plant_id": df["plant_id"]})
    for t in TRAITS:
        values = np.full((len(df), max(len(cols[t]), 1)), np.nan)
        for j, c in enumerate(cols[t]):
            for i, v in enumerate(df[c]):
                if v == "":
                    continue
                try:
                    values[i, j] = float(v)
                except ValueError:
                    raise ManifestError(f"{path}, row {i + 1}: column {c} must be a number, got {v!r}") from None
                if not np.isfinite(values[i, j]) or values[i, j] <= 0:
                    raise ManifestError(f"{path}, row {i + 1}: column {c} must be a positive length in mm, got {v!r}")
        n = np.sum(np.isfinite(values), axis=1)
        with np.errstate(invalid="ignore"):
            mean = np.where(n > 0, np.nansum(values, axis=1) / np.maximum(n, 1), np.nan)
            centred = np.where(np.isfinite(values), values - mean[:, None], 0.0)
            sd = np.where(n > 1, np.sqrt(np.sum(centred**2, axis=1) / np.maximum(n - 1, 1)), np.nan)
        out[f"{t}_mm"] = mean
        out[f"{t}_sd_mm"] = sd
        out[f"{t}_n"] = n.astype(int)
    return out[
        ["plant_id", "diameter_mm", "thickness_mm", "diameter_sd_mm", "thickness_sd_mm", "diameter_n", "thickness_n"]
    ]
