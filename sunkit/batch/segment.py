"""``sunkit segment``: segment every capture of a manifest and write YOLO-seg predictions.

It runs on the same per-row shard machinery as ``sunkit measure`` (:mod:`sunkit.batch.shards`):
each capture's result (its label file, or why it has none) is recorded in ``OUT/.shards`` as soon
as it is known, so ``resume=True`` (``sunkit segment --resume``) after a killed run segments only
the captures whose shard is missing, and writes the same bytes as an uninterrupted run. The model
side (torch) is imported only when a predictor is loaded, so this module imports fast.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import sunkit
from sunkit.batch.executors import run_serial
from sunkit.batch.run import code_fingerprint
from sunkit.batch.shards import (
    SHARD_SCHEMA,
    gather_records,
    plan_rows,
    prepare_out_dir,
    read_shards,
    record_results,
)
from sunkit.errors import CaptureError, DataFileError, IntrinsicsError, SunkitError, ValidationError
from sunkit.io import read_capture, read_color, read_samples, write_labels, write_samples
from sunkit.provenance import hash_files, now_utc, write_provenance
from sunkit.seg.weights import DEFAULT_WEIGHTS  # a path only: torch loads when a file is read

if TYPE_CHECKING:
    from sunkit.seg.predict import Predictor
    from sunkit.seg.predict_config import PredictConfig

__all__ = ["segment_samples"]

logger = logging.getLogger(__name__)
_OUTPUTS = ("samples.csv",)


def _label_names(df) -> list[str]:
    """One unique label file name per row: the colour file's stem, made unique with the row number."""
    stems = [Path(c).stem for c in df["color"]]
    counts: dict[str, int] = {}
    for s in stems:
        counts[s] = counts.get(s, 0) + 1
    return [f"{s}.txt" if counts[s] == 1 else f"{s}_row{r}.txt" for s, r in zip(stems, df["row"], strict=True)]


@dataclasses.dataclass(frozen=True)
class _SegmentTask:
    """One capture to segment into ``label_path``."""

    row: int
    plant_id: str
    view: str
    color: str
    label_path: str
    fingerprint: str
    depth: str = ""  # with an RGB + depth model (Predictor.needs_depth): its depth and intrinsics files
    intrinsics: str = ""


def _record(plant_id: str, view: str, error: str, labels: str = "", n_instances: int = 0) -> dict[str, Any]:
    return {"plant_id": plant_id, "view": view, "status": "failed" if error else "ok", "error": error,
            "labels": labels, "n_instances": int(n_instances)}


def _segment_task(predictor: Predictor):
    """``task -> shard payload``: segment one capture and write its label file."""

    def run(task: _SegmentTask) -> dict[str, Any]:
        try:
            if task.depth:  # an RGB + depth model reads the capture's depth too
                capture = read_capture(task.color, task.depth, task.intrinsics, view=task.view)
                result = predictor.predict(capture.color, view=task.view, depth_mm=capture.depth_mm())
            else:
                result = predictor.predict(read_color(task.color), view=task.view)
        except (DataFileError, CaptureError, IntrinsicsError) as e:
            record = _record(task.plant_id, task.view, str(e))
        else:
            instances = result.to_label_instances()
            write_labels(task.label_path, instances)
            record = _record(task.plant_id, task.view, "", str(Path(task.label_path).resolve()), len(instances))
        return {"schema": SHARD_SCHEMA, "fingerprint": task.fingerprint, "row": task.row, "plant_id": task.plant_id, "view": task.view,
                "record": record, "traceback": None}

    return run


def _write_overlays(samples_csv: Path, folder: Path) -> int:
    """The quality-control PNGs of a segmentation's manifest (:func:`sunkit.plots.write_overlays`); stale
    PNGs removed. Returns how many were written."""
    from sunkit.plots.overlays import write_overlays  # numpy / OpenCV drawing, loaded only when asked for

    written = {p for p in write_overlays(samples_csv, folder) if p is not None}
    for old in folder.glob("*.png") if folder.is_dir() else ():
        if old not in written:
            old.unlink()
    return len(written)


def segment_samples(
    samples_csv: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    config: PredictConfig | None = None,
    weights: str | os.PathLike[str] | None = None,
    device: str = "cpu",
    predictor: Predictor | None = None,
    resume: bool = False,
    progress: bool = True,
    save_overlays: bool = False,
) -> Path:
    """Segment every capture of a manifest and write YOLO-seg predictions.

    Writes one label file per capture into ``out_dir`` (``class x1 y1 ... conf`` per fragment of each
    class mask, see :meth:`sunkit.seg.result.SegResult.to_label_instances`), ``out_dir/samples.csv``
    (the input manifest with its ``labels`` column pointing at the predictions, all paths relative to
    ``out_dir``, plus a ``segment_error`` column: '' or why the row has no prediction) and
    ``out_dir/provenance.json``, whose parameters are the predictor's resolved
    :meth:`~sunkit.seg.predict.PredictConfig.to_dict` and the device.

    Parameters
    ----------
    samples_csv : path
        Input manifest (``data_manifests/CONTRACT.md``).
    out_dir : path
        Output folder (created); must not be the manifest's own folder.
    config : PredictConfig, optional
        Predictor settings (:func:`sunkit.seg.predict.load_predictor`); default the deployed ones, with
        image size, zoom and refiner as the weights were trained.
    weights : path, optional
        Weights file; default :data:`sunkit.seg.weights.DEFAULT_WEIGHTS`.
    device : str
        Torch device.
    predictor : Predictor, optional
        Use this predictor instead of loading ``weights`` with ``config`` (``weights`` is then only
        recorded).
    resume : bool
        Reuse the results of an earlier (possibly killed) run in ``out_dir`` whose inputs, weights,
        predictor settings and code are unchanged (module docstring).
    progress : bool
        Show a progress bar.
    save_overlays : bool
        Also write one quality-control PNG per segmented capture into ``out_dir/overlays/``: the
        predicted masks' outlines on the colour image, disc surface cyan and disc edge magenta
        (:func:`sunkit.plots.write_overlays`, named like the label files); PNGs of an earlier run
        that this run did not write are removed.

    Returns
    -------
    pathlib.Path
        ``out_dir/samples.csv``.

    Raises
    ------
    DataFileError, ManifestError
        The manifest is missing or unusable as a whole.
    ModelError
        The weights cannot be loaded.
    """
    started = now_utc()
    samples_csv = Path(samples_csv)
    out = Path(out_dir)
    df = read_samples(samples_csv, strict=False)
    if out.resolve() == samples_csv.resolve().parent:
        raise ValidationError(f"{out}: out_dir must differ from the manifest's folder (it would overwrite {samples_csv.name})")
    weights_used = None if weights is None else Path(weights)  # recorded in the provenance
    if predictor is None:
        from sunkit.seg.predict import load_predictor  # heavy (torch): only when a model is loaded

        weights_used = Path(DEFAULT_WEIGHTS if weights is None else weights)
        predictor = load_predictor(weights_used, config, device=device)
    out.mkdir(parents=True, exist_ok=True)
    shard_dir = prepare_out_dir(out, resume=resume, outputs=_OUTPUTS)
    names = _label_names(df)
    depth = bool(getattr(predictor, "needs_depth", False))
    path_columns = ("color", "depth", "intrinsics") if depth else ("color",)
    hashes = hash_files(p for c in path_columns for p in df[c] if p)
    common = {  # what every capture's fingerprint shares
        "runner": "segment",
        "sunkit": sunkit.__version__,
        "code_sha256": code_fingerprint(),
        "weights_sha256": hash_files([str(weights_used)])[str(weights_used)] if weights_used else None,
        "predict_config": predictor.config.to_dict(),
    }
    label_of = {int(r): str(out / name) for r, name in zip(df["row"], names, strict=True)}

    def make_task(row: Mapping[str, Any], fingerprint: str) -> _SegmentTask:
        return _SegmentTask(int(row["row"]), str(row["plant_id"]), str(row["view"]), str(row["color"]),
                            label_of[int(row["row"])], fingerprint,
                            *((str(row["depth"]), str(row["intrinsics"])) if depth else ()))

    records, fingerprints, tasks = plan_rows(
        df, hashes, common, read_shards(out) if resume else {}, path_columns=path_columns,
        failed_record=_record, make_task=make_task,
    )
    results = run_serial(_segment_task(predictor), tasks)
    transient = record_results(results, shard_dir, total=len(df), todo=len(tasks), progress=progress,
                               desc="segment")
    full = gather_records(out, df, records, fingerprints, transient, failed_record=_record)
    labels_col: list[str] = []
    errors: list[str] = []
    n_found = 0
    for row_error, record in zip(df["row_error"], full, strict=True):  # plan_rows / record_results log them
        err = str(row_error or "") or str(record["error"])
        labels_col.append("" if err else record["labels"])
        errors.append(err)
        n_found += bool(record.get("n_instances"))
    df = df.copy()
    df["labels"] = labels_col
    df["segment_error"] = errors
    csv_path = out / "samples.csv"
    write_samples(df.drop(columns=["row_error"], errors="ignore"), csv_path)
    n_overlays = _write_overlays(csv_path, out / "overlays") if save_overlays else None
    try:
        write_provenance(
            out,
            inputs={"manifest": samples_csv},
            parameters={**predictor.config.to_dict(), "device": str(predictor.device)},
            weights=weights_used,
            started_at=started,
            finished_at=now_utc(),
            extra={"captures": len(df), "with_detections": n_found, "failed": sum(bool(e) for e in errors),
                   **({} if n_overlays is None else {"overlays": n_overlays})},
        )
    except (OSError, SunkitError) as e:  # provenance is a record, not the result
        logger.warning("%s: could not write provenance (%s)", out, e)
    return csv_path
