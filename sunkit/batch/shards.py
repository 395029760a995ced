"""Per-row result shards of a manifest runner: fingerprints, atomic JSON writes, resume planning.

A runner over a ``samples.csv`` manifest (``data_manifests/CONTRACT.md``) gives each valid row a
*fingerprint* (:func:`row_fingerprint`: the row's identity, paths and file hashes plus what every row
shares, e.g. parameters and a code hash) and records each row's result as soon as it is known in
``OUT/.shards/<fingerprint>.json`` (:func:`write_shard`: temporary file, ``fsync``,
:func:`os.replace`), so a ``kill -9`` loses at most the rows in flight. On resume a row whose shard
exists is not run again (:func:`plan_rows`). Nothing here knows what a row's result is: the
runner passes its record builders and task factory in.

A shard payload is a JSON object with the keys ``schema`` (:data:`SHARD_SCHEMA`), ``fingerprint``,
``row``, ``plant_id``, ``view``, ``record`` (the row's table record, a dict) and ``traceback``; a
measurement's payload also has ``geometry`` (what the view fitted, or ``None``), which
:func:`gather_records` writes beside the tables as ``OUT/geometry/<row>.json``
(:data:`GEOMETRY_DIR`; :func:`write_geometry_files`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shutil
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd
from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

__all__ = [
    "GEOMETRY_DIR",
    "SHARD_DIR",
    "SHARD_SCHEMA",
    "fsync_dir",
    "gather_records",
    "hash_sources",
    "plan_rows",
    "prepare_out_dir",
    "read_shard",
    "read_shards",
    "record_results",
    "row_fingerprint",
    "to_jsonable",
    "write_atomic",
    "write_row_geometry",
    "write_geometry_files",
    "write_shard",
]

logger = logging.getLogger(__name__)

SHARD_DIR = ".shards"
"""Folder of the shards inside a run's output folder."""
SHARD_SCHEMA = 1
"""Version of the shard format (a shard of another version is ignored)."""
GEOMETRY_DIR = "geometry"
"""Folder, inside a run's output folder, of the per-capture geometry files (``<row>.json``)."""

TaskT = TypeVar("TaskT")
FailedRecord = Callable[[str, str, str], dict[str, Any]]
"""``(plant_id, view, error) -> record`` of a row that has no result."""


def to_jsonable(value: Any) -> Any:
    """``value`` with numpy arrays and scalars, tuples and paths turned into plain JSON types.

    Parameters
    ----------
    value : object
        Nested mappings, sequences, numpy values, paths and JSON scalars.

    Returns
    -------
    object
        Mappings as ``dict`` with ``str`` keys, arrays and tuples as lists, numpy scalars as Python
        scalars, paths as ``str``; anything else unchanged.
    """
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return [to_jsonable(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return value


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically: a temporary file beside it, ``fsync``, rename.

    Parameters
    ----------
    path : Path
        Destination; a reader sees the old file or the whole new one, never a part.
    text : str
        File content.
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def fsync_dir(path: Path) -> None:
    """``fsync`` a folder (its renamed entries reach the disk); a no-op where that is unsupported."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # not supported on this platform / file system
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_shard(shard_dir: Path, payload: Mapping[str, Any]) -> None:
    """Write one shard payload atomically as ``shard_dir/<fingerprint>.json``."""
    # insertion order kept (not sort_keys): the record's key order is the table's column order
    write_atomic(shard_dir / f"{payload['fingerprint']}.json", json.dumps(payload) + "\n")


def read_shards(out_dir: str | os.PathLike[str], *, geometry: bool = True) -> dict[str, dict[str, Any]]:
    """Read the per-capture result shards of a run folder.

    Parameters
    ----------
    out_dir : str or PathLike
        A run's output folder (e.g. of ``sunkit measure``).
    geometry : bool, keyword-only
        Keep each payload's ``geometry`` (the fitted outline and planes, the bulk of a shard); False
        drops it, so that the shards of a long run fit in little memory (``--resume`` needs only
        their records).

    Returns
    -------
    dict of str to dict
        ``{fingerprint: payload}``; payload keys ``row``, ``plant_id``, ``view``, ``record`` (the
        table row, for ``sunkit measure`` the views.csv row: ``ViewMeasurement.to_dict()`` or a
        failure), ``traceback`` (unexpected errors). Unreadable or partial shards, and shards of
        another schema, are skipped with a warning (their rows are run again on resume).
    """
    shard_dir = Path(out_dir) / SHARD_DIR
    shards: dict[str, dict[str, Any]] = {}
    if not shard_dir.is_dir():
        return shards
    for path in sorted(shard_dir.glob("*.json")):
        payload = read_shard(path)
        if payload is not None:
            if not geometry:
                payload.pop("geometry", None)
            shards[path.stem] = payload
    return shards


def read_shard(path: Path) -> dict[str, Any] | None:
    """One shard's payload; None (with a warning) when it is unreadable, partial or of another format."""
    try:
        payload = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        logger.warning("%s: unreadable shard skipped (%s)", path, exc)
        return None
    if (
        not isinstance(payload, dict)
        or payload.get("schema") != SHARD_SCHEMA
        or payload.get("fingerprint") != path.stem
        or not isinstance(payload.get("record"), dict)
    ):
        logger.warning("%s: shard of another format skipped", path)
        return None
    return payload


def hash_sources(root: Path, parts: Sequence[str]) -> str:
    """SHA-256 over the Python source files under ``root/part`` for each part (a folder or a file).

    Parameters
    ----------
    root : Path
        Package folder the parts are relative to.
    parts : sequence of str
        Sub-folders (every ``*.py`` below them, in sorted order) or single files.

    Returns
    -------
    str
        Hex digest over each file's path relative to ``root`` and its bytes.
    """
    digest = hashlib.sha256()
    for part in parts:
        where = root / part
        files = sorted(where.rglob("*.py")) if where.is_dir() else [where]
        for path in files:
            if path.is_file():
                digest.update(path.relative_to(root).as_posix().encode() + b"\0")
                digest.update(path.read_bytes())
    return digest.hexdigest()


def row_fingerprint(
    row: Mapping[str, Any],
    hashes: Mapping[str, str | None],
    common: Mapping[str, Any],
    *,
    path_columns: Sequence[str],
) -> str:
    """Fingerprint of one manifest row: what its result depends on.

    Parameters
    ----------
    row : mapping
        Manifest row (``plant_id``, ``view`` and the ``path_columns``).
    hashes : mapping of str to str or None
        SHA-256 of each input file by path (``sunkit.provenance.hash_files``).
    common : mapping
        What every row of the run shares (parameters, versions, code hash); JSON-serialisable,
        anything else enters by ``repr``.
    path_columns : sequence of str, keyword-only
        The row's file columns.

    Returns
    -------
    str
        SHA-256 hex digest (the name of the row's shard).
    """
    paths = {c: str(row[c]) for c in path_columns}
    ident = {
        "schema": SHARD_SCHEMA,
        "plant_id": str(row["plant_id"]),
        "view": str(row["view"]),
        "paths": paths,
        "sha256": {c: hashes.get(p) for c, p in paths.items() if p},
        **common,
    }
    return hashlib.sha256(json.dumps(ident, sort_keys=True, default=repr).encode()).hexdigest()


def prepare_out_dir(out: Path, *, resume: bool, outputs: Sequence[str]) -> Path:
    """Create ``out/.shards`` (emptied unless resuming); remove stale outputs and temporary files.

    Parameters
    ----------
    out : Path
        The run's output folder (created when missing).
    resume : bool, keyword-only
        Keep the shards of an earlier run.
    outputs : sequence of str, keyword-only
        File names in ``out`` that the run writes at its end (removed now, so a killed run leaves
        none of an older run's).

    Returns
    -------
    Path
        The shard folder.
    """
    shard_dir = out / SHARD_DIR
    if not resume and shard_dir.exists():
        shutil.rmtree(shard_dir)
    shard_dir.mkdir(parents=True, exist_ok=True)
    for stale in (*(out / name for name in outputs), *shard_dir.glob(".*.tmp")):
        stale.unlink(missing_ok=True)
    return shard_dir


def plan_rows(
    manifest: pd.DataFrame,
    hashes: Mapping[str, str | None],
    common: Mapping[str, Any],
    existing: Mapping[str, Any],
    *,
    path_columns: Sequence[str],
    failed_record: FailedRecord,
    make_task: Callable[[Mapping[str, Any], str], TaskT],
) -> tuple[list[dict[str, Any] | None], list[str | None], list[TaskT]]:
    """Per manifest row: a failed record (invalid row) or a fingerprint; and the tasks still to run.

    Parameters
    ----------
    manifest : pandas.DataFrame
        ``sunkit.io.read_samples(..., strict=False)`` output (``row`` and ``row_error`` columns).
    hashes, common : mapping
        As for :func:`row_fingerprint`.
    existing : mapping
        Shards already on disk (:func:`read_shards`); a row whose fingerprint is among them is not
        run again.
    path_columns : sequence of str, keyword-only
        The rows' file columns.
    failed_record : callable, keyword-only
        ``(plant_id, view, error) -> record`` for an invalid row.
    make_task : callable, keyword-only
        ``(row, fingerprint) -> task`` for a row to run.

    Returns
    -------
    records : list of dict or None
        Per row: the failed record of an invalid row, else ``None``.
    fingerprints : list of str or None
        Per row: its fingerprint, ``None`` for an invalid row.
    tasks : list
        The rows to run, in manifest order.
    """
    records: list[dict[str, Any] | None] = [None] * len(manifest)
    fingerprints: list[str | None] = [None] * len(manifest)
    tasks: list[TaskT] = []
    for i, row in enumerate(manifest.to_dict("records")):
        if row["row_error"]:
            records[i] = failed_record(str(row["plant_id"]), str(row["view"]), f"ManifestError: {row['row_error']}")
            logger.warning("row %d failed: %s", row["row"], row["row_error"])
            continue
        fingerprints[i] = fp = row_fingerprint(row, hashes, common, path_columns=path_columns)
        if fp in existing:
            continue
        tasks.append(make_task(row, fp))
    return records, fingerprints, tasks


def record_results(
    results: Iterable[dict[str, Any]], shard_dir: Path, *, total: int, todo: int, progress: bool, desc: str
) -> dict[str, dict[str, Any]]:
    """Write each result's shard as it arrives (before the next is awaited); return the transient ones.

    Parameters
    ----------
    results : iterable of dict
        Shard payloads as the executor yields them; one with ``transient`` true (a worker failure)
        gets no shard, so a resumed run tries its row again.
    shard_dir : Path
        Where the shards go.
    total, todo : int, keyword-only
        Rows of the manifest, and rows being run now (the progress bar starts at ``total - todo``).
    progress : bool, keyword-only
        Show a tqdm progress bar (log records are printed above it).
    desc : str, keyword-only
        Label of the progress bar.

    Returns
    -------
    dict of str to dict
        ``{fingerprint: payload}`` of the transient results.
    """
    transient: dict[str, dict[str, Any]] = {}
    bar = tqdm(total=total, initial=total - todo, desc=desc, unit="capture", disable=not progress)
    with bar, logging_redirect_tqdm() if progress else contextlib.nullcontext():  # warnings above the bar
        for payload in results:
            if payload.get("transient"):
                transient[payload["fingerprint"]] = payload
            else:
                write_shard(shard_dir, payload)
            record = payload["record"]
            if record.get("status") != "ok":
                logger.warning(
                    "row %d (plant %s, %s view) failed: %s", payload["row"], record["plant_id"], record["view"],
                    record["error"],
                )
            bar.update(1)
    fsync_dir(shard_dir)
    return transient


def gather_records(
    out: Path,
    manifest: pd.DataFrame,
    records: Sequence[dict[str, Any] | None],
    fingerprints: Sequence[str | None],
    transient: Mapping[str, Mapping[str, Any]],
    *,
    failed_record: FailedRecord,
) -> list[dict[str, Any]]:
    """Every row's record in manifest order, read from the shards on disk; the rows' geometry files.

    Reading the shards back (rather than keeping the results in memory) gives fresh and resumed
    runs the same bytes. They are read one at a time: payloads that carry ``geometry`` get their
    ``OUT/geometry/<row>.json`` at once (:func:`write_geometry_files`, the row numbered as in
    ``manifest["row"]``) and only the records stay in memory, so a long run's memory does not grow
    with the geometry of its captures.

    Parameters
    ----------
    out : Path
        The run's output folder.
    manifest : pandas.DataFrame
        The manifest (``plant_id``, ``view``).
    records, fingerprints : sequence
        As returned by :func:`plan_rows`.
    transient : mapping
        As returned by :func:`record_results`.
    failed_record : callable, keyword-only
        ``(plant_id, view, error) -> record`` for a row whose result is missing.

    Returns
    -------
    list of dict
        One record per manifest row (a copy of the shard's ``record``).
    """
    shard_dir = out / SHARD_DIR
    full = []
    written: set[str] = set()
    rows = manifest["row"].tolist() if "row" in manifest.columns else list(range(1, len(manifest) + 1))
    for i, (record, fp) in enumerate(zip(records, fingerprints, strict=True)):
        if fp is not None:  # a valid row: its result is in a shard (or transient)
            path = shard_dir / f"{fp}.json"
            payload = (read_shard(path) if path.is_file() else None) or transient.get(fp)
            if payload is None:  # cannot happen unless the shard folder was changed under us
                plant_id, view = str(manifest["plant_id"].iloc[i]), str(manifest["view"].iloc[i])
                record = failed_record(plant_id, view, "result lost: no shard written")
            else:
                record = dict(payload["record"])
                if payload.get("geometry") is not None:
                    written.add(write_row_geometry(out, int(rows[i]), fp, record, payload))
        full.append(record)
    _drop_stale_geometry(out, written)
    return full


def write_geometry_files(out: Path, items: Sequence[tuple[int, Mapping[str, Any]]]) -> None:
    """Write one geometry file per measured row, ``out/geometry/<row>.json``, and drop stale ones.

    Each file is a JSON object ``{"row", "fingerprint", "record", "geometry"}``: the manifest row
    number (1-based, as ``views.csv`` orders its rows), the capture's fingerprint, its ``views.csv``
    record and what it fitted (``MeasuredGeometry.to_dict()``, mm, camera frame);
    ``ViewMeasurement.from_dict({**d["record"], "geometry": d["geometry"]})`` reads it back. A file
    whose bytes would not change is not rewritten; files ``<digits>.json`` of rows without geometry
    (failed rows, rows of an earlier run) are removed. Nothing happens when there is no geometry
    and no ``geometry`` folder (a run of another kind).

    Parameters
    ----------
    out : Path
        The run's output folder.
    items : sequence of (int, mapping)
        ``(row, content)`` per row that has geometry.
    """
    out = Path(out)
    if not items and not (out / GEOMETRY_DIR).is_dir():
        return
    _drop_stale_geometry(out, {_write_geometry(out, row, content) for row, content in items})


def write_row_geometry(out: Path, row: int, fingerprint: str, record: Mapping[str, Any],
                       payload: Mapping[str, Any]) -> str:
    """Write ``out/geometry/<row>.json`` of one measured row from its shard ``payload`` (with a
    ``geometry``) and its ``views.csv`` ``record``; returns the file's name."""
    content = {"row": int(row), "fingerprint": fingerprint, "record": record, "geometry": payload["geometry"]}
    if payload.get("mask_outlines") is not None:  # a model-mask run: what the model segmented
        content["mask_outlines"] = payload["mask_outlines"]
    return _write_geometry(out, int(row), content)


def _write_geometry(out: Path, row: int, content: Mapping[str, Any]) -> str:
    """Write ``out/geometry/<row>.json`` unless its bytes would not change; its file name."""
    gdir = out / GEOMETRY_DIR
    gdir.mkdir(parents=True, exist_ok=True)
    path = gdir / f"{row}.json"
    text = json.dumps(to_jsonable(content)) + "\n"
    with contextlib.suppress(OSError):
        if path.read_text(encoding="utf-8") == text:
            return path.name
    write_atomic(path, text)
    return path.name


def _drop_stale_geometry(out: Path, keep: set[str]) -> None:
    """Remove ``out/geometry/<digits>.json`` files not in ``keep`` (and sync the folder)."""
    gdir = out / GEOMETRY_DIR
    if not gdir.is_dir():
        return
    for path in gdir.glob("*.json"):
        if path.stem.isdigit() and path.name not in keep:
            path.unlink(missing_ok=True)
    fsync_dir(gdir)
