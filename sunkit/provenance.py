"""Provenance records: what went into an output folder, so any number in it can be traced and reproduced.

Every sunkit command that writes an output folder (``synth``, ``segment``, ``measure``, ``evaluate``)
writes ``provenance.json`` next to its tables::

    from sunkit.provenance import write_provenance
    write_provenance(out_dir, inputs={"manifest": samples_csv}, parameters=config,
                     started_at=t0)

The record holds

- ``inputs``: SHA-256 of every input file (streamed in 1 MiB chunks, so hashing costs about one read
  of the data), grouped by role; a missing file is recorded as ``null``;
- ``parameters``: the resolved parameters (a dataclass, a mapping, or anything with ``to_dict()``);
- ``weights``: path and SHA-256 of the model weights, when a model was used;
- ``sunkit_version`` and ``git`` (revision and whether the checkout had uncommitted changes; ``null``
  when sunkit does not run from a git checkout);
- ``versions`` of Python, numpy, open3d and the other libraries that shape the numbers (read from the
  installed package metadata, so nothing heavy is imported);
- ``command`` (the command line), ``started_at`` and ``finished_at`` (ISO 8601, UTC) and ``host``.

The JSON is written atomically (a temporary file, then :func:`os.replace`) with sorted keys.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import importlib.metadata
import json
import logging
import math
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import sunkit

__all__ = [
    "PROVENANCE_NAME",
    "collect",
    "git_revision",
    "hash_file",
    "hash_files",
    "library_versions",
    "now_utc",
    "write_provenance",
]

logger = logging.getLogger(__name__)

PROVENANCE_NAME = "provenance.json"
"""File name of the provenance record inside an output folder."""

_CHUNK_BYTES = 1 << 20
_LIBRARIES = (
    "numpy",
    "scipy",
    "pandas",
    "open3d",
    "opencv-python-headless",
    "pillow",
    "scikit-learn",
    "torch",
    "onnxruntime",
    "dask",
    "distributed",
)


def now_utc() -> str:
    """Return the current time as an ISO 8601 string in UTC, to the second (``2026-01-31T12:00:00Z``)."""
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def hash_file(path: str | os.PathLike[str], *, chunk_bytes: int = _CHUNK_BYTES) -> str:
    """Return the SHA-256 hex digest of a file, read in chunks.

    Parameters
    ----------
    path : str or PathLike
        File to hash.
    chunk_bytes : int, keyword-only
        Read size in bytes; the memory used is one chunk whatever the file size.

    Returns
    -------
    str
        64 lowercase hex digits.

    Raises
    ------
    OSError
        When the file cannot be opened or read (``FileNotFoundError`` for a missing file).
    """
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(chunk_bytes):
            digest.update(chunk)
    return digest.hexdigest()


def _hash_or_none(path: str) -> str | None:
    try:
        return hash_file(path)
    except OSError as exc:
        logger.debug("cannot hash %s: %s", path, exc)
        return None


def hash_files(paths: Iterable[str | os.PathLike[str]], *, threads: int = 4) -> dict[str, str | None]:
    """Hash many files, in a few threads (hashlib releases the GIL while it hashes).

    Parameters
    ----------
    paths : iterable of str or PathLike
        Files to hash; duplicates are hashed once; blank entries are skipped.
    threads : int, keyword-only
        Number of hashing threads.

    Returns
    -------
    dict of str to (str or None)
        ``{path: sha256}`` in first-seen order; ``None`` for a file that is missing or unreadable.
    """
    unique = list(dict.fromkeys(str(p) for p in paths if str(p)))
    if not unique:
        return {}
    with ThreadPoolExecutor(max_workers=max(1, min(threads, len(unique)))) as pool:
        digests = list(pool.map(_hash_or_none, unique))
    return dict(zip(unique, digests, strict=True))


def git_revision(path: str | os.PathLike[str] | None = None) -> dict[str, Any] | None:
    """Return the git revision of the checkout that holds ``path`` (default: the sunkit package).

    Returns
    -------
    dict or None
        ``{"revision": 40-hex str, "dirty": bool}``; ``None`` when ``path`` is not inside a git
        checkout, the checkout has no commit yet, or git is not installed.
    """
    where = Path(path) if path is not None else Path(sunkit.__file__).resolve().parent
    try:
        rev = subprocess.run(
            ["git", "-C", str(where), "rev-parse", "--verify", "--quiet", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
        if rev.returncode != 0 or not rev.stdout.strip():
            return None
        status = subprocess.run(
            ["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=30,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        logger.debug("git revision unavailable: %s", exc)
        return None
    dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
    return {"revision": rev.stdout.strip(), "dirty": dirty}


def library_versions(names: Sequence[str] = _LIBRARIES) -> dict[str, str | None]:
    """Return installed versions of Python and of the libraries that shape sunkit's numbers.

    Versions come from package metadata (nothing is imported); a library that is not installed is
    ``None``.
    """
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in names:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def _jsonable(value: Any) -> Any:
    """Turn parameters (dataclasses, mappings, paths, numpy scalars, tuples) into JSON values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _jsonable(dataclasses.asdict(value))
    if hasattr(value, "to_dict") and callable(value.to_dict):
        return _jsonable(value.to_dict())
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        items = sorted(value, key=str) if isinstance(value, (set, frozenset)) else value
        return [_jsonable(v) for v in items]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        return _jsonable(value.item())
    return repr(value)


def _group_inputs(
    inputs: Mapping[str, str | os.PathLike[str] | Iterable[str | os.PathLike[str]]] | None,
) -> dict[str, dict[str, str | None]]:
    groups: dict[str, dict[str, str | None]] = {}
    for role, value in (inputs or {}).items():
        paths = [value] if isinstance(value, (str, os.PathLike)) else list(value)
        groups[str(role)] = hash_files(paths)
    return groups


def collect(
    *,
    inputs: Mapping[str, Any] | None = None,
    input_hashes: Mapping[str, Mapping[str, str | None]] | None = None,
    parameters: Any = None,
    weights: str | os.PathLike[str] | None = None,
    command: Sequence[str] | str | None = None,
    started_at: str | None = None,
    finished_at: str | None = None,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Collect a provenance record (a JSON-ready dict).

    Parameters
    ----------
    inputs : mapping, keyword-only
        ``{role: path or iterable of paths}``, e.g. ``{"manifest": csv, "captures": [png, ...]}``;
        each file is hashed (SHA-256, streamed).
    input_hashes : mapping, keyword-only
        Hashes the caller has already computed, ``{role: {path: sha256 or None}}``; merged with
        ``inputs`` without hashing again.
    parameters : dataclass, mapping or object with ``to_dict()``, keyword-only
        The resolved parameters of the run.
    weights : str or PathLike, keyword-only
        Model weights file; its path and SHA-256 are recorded.
    command : sequence of str or str, keyword-only
        The command line; default ``sys.argv``.
    started_at, finished_at : str, keyword-only
        ISO 8601 UTC times (see :func:`now_utc`); ``started_at`` defaults to now.
    extra : mapping, keyword-only
        Further JSON-ready keys (counts, notes), stored under ``extra``.

    Returns
    -------
    dict
        The record described in the module docstring.
    """
    groups = _group_inputs(inputs)
    for role, hashes in (input_hashes or {}).items():
        groups.setdefault(str(role), {}).update({str(k): v for k, v in hashes.items()})
    if command is None:
        command = list(sys.argv)
    command_line = command if isinstance(command, str) else shlex.join(str(c) for c in command)
    weights_record = None
    if weights is not None:
        weights_record = {"path": os.fspath(weights), "sha256": _hash_or_none(os.fspath(weights))}
    return {
        "sunkit_version": sunkit.__version__,
        "git": git_revision(),
        "versions": library_versions(),
        "host": {"platform": platform.platform(), "machine": platform.machine(), "cpus": os.cpu_count()},
        "command": command_line,
        "cwd": os.getcwd(),
        "started_at": started_at or now_utc(),
        "finished_at": finished_at,
        "inputs": groups,
        "parameters": _jsonable(parameters),
        "weights": weights_record,
        "extra": _jsonable(dict(extra or {})),
    }


def write_provenance(
    out_dir: str | os.PathLike[str],
    record: Mapping[str, Any] | None = None,
    **collect_kwargs: Any,
) -> Path:
    """Write ``out_dir/provenance.json`` atomically.

    Parameters
    ----------
    out_dir : str or PathLike
        Output folder (created when missing).
    record : mapping, optional
        A record from :func:`collect`; when omitted, one is collected from ``collect_kwargs``.
    **collect_kwargs
        Keyword arguments of :func:`collect` (``inputs``, ``parameters``, ``weights``, ...).

    Returns
    -------
    pathlib.Path
        Path of the written file.
    """
    if record is not None and collect_kwargs:
        raise TypeError("write_provenance: pass either a record or collect() keywords, not both")
    if record is None:
        record = collect(**collect_kwargs)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / PROVENANCE_NAME
    tmp = path.with_name(f".{PROVENANCE_NAME}.{os.getpid()}.tmp")
    text = json.dumps(_jsonable(record), indent=2, sort_keys=True, allow_nan=False) + "\n"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path
