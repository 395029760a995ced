"""Quality-control thumbnails of a measurement run's captures, for the report and for a quick look.

:func:`run_thumbnails` finds a run's captures from its ``provenance.json`` (the manifest that was
measured), and draws, per view of the plants asked for, a crop of the colour image around the head
with what was measured on it (:func:`sunkit.plots.qc_thumbnail`):

- the mask outlines: an overlay PNG when one exists (``<run>/overlays/<row>.png``, as
  :func:`sunkit.plots.write_overlay` writes it for a manifest row; or the PNG of ``sunkit segment
  --save-overlays`` in ``<run>/overlays/`` or in ``overlays/`` beside the manifest, a manifest
  written by ``sunkit segment``), else the label polygons when the run measured them (``--masks
  labels``), else the model's mask outlines that a model-mask run stores in the view's geometry file
  (``mask_outlines``; a view that failed has no geometry file, so no outline);
- the geometry the view fitted (``<run>/geometry/<row>.json``): outline points green on the fitted
  model and orange off it, the fitted ellipse or the band's boundary circles in white.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sunkit.errors import SunkitError
from sunkit.io import outline_masks, rasterize_labels, read_color, read_intrinsics, read_labels, read_samples
from sunkit.plots.overlays import _overlay_names, qc_thumbnail

__all__ = ["ViewThumbnail", "read_run_provenance", "run_thumbnails"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class ViewThumbnail:
    """One view's quality-control picture.

    Attributes
    ----------
    plant_id, view : str
    row : int
        The capture's 1-based manifest row (its line in ``views.csv``).
    image : (h, w, 3) uint8 or None
        The thumbnail; None when the capture could not be read (``note`` says why).
    note : str
        What the picture shows (``mask outlines: labels; measured outline and fit``) or why there
        is none.
    """

    plant_id: str
    view: str
    row: int
    image: np.ndarray | None
    note: str


def read_run_provenance(run_dir: str | os.PathLike[str]) -> dict | None:
    """A run's ``provenance.json`` as a dict, or None when it is missing or not JSON.

    Parameters
    ----------
    run_dir : path
        The output folder of ``sunkit measure`` or ``sunkit segment``.

    Returns
    -------
    dict or None
    """
    path = Path(run_dir) / "provenance.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return doc if isinstance(doc, dict) else None


def _manifest(prov: dict) -> Path | None:
    manifest = (prov.get("inputs") or {}).get("manifest") or {}
    paths = list(manifest) if isinstance(manifest, dict) else [manifest]
    return Path(paths[0]) if paths and Path(paths[0]).is_file() else None


def _model_outlines(path: Path) -> dict | None:
    """The model's mask outlines stored in a geometry file (``mask_outlines``), or None."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    outlines = doc.get("mask_outlines") if isinstance(doc, dict) else None
    return outlines if isinstance(outlines, dict) else None


def _thumbnail(row, name: str, run: Path, manifest: Path, masks_source: str | None, max_side_px: int
               ) -> ViewThumbnail:
    from sunkit.batch.capture import read_view_geometry  # the geometry file's reader

    base = dict(plant_id=str(row["plant_id"]), view=str(row["view"]), row=int(row["row"]))
    try:
        color = read_color(row["color"])
        intr = read_intrinsics(row["intrinsics"])
        notes, masks = [], None
        gpath = run / "geometry" / f"{int(row['row'])}.json"
        candidates = (run / "overlays" / f"{int(row['row'])}.png", run / "overlays" / name,
                      manifest.parent / "overlays" / name)
        overlay = next((p for p in candidates if p.is_file()), None)
        png = read_color(overlay) if overlay is not None else None
        if png is not None and png.shape == color.shape:
            color = png
            notes.append(f"mask outlines: overlays/{overlay.name}")
        elif masks_source == "labels" and row.get("labels"):
            masks = rasterize_labels(read_labels(row["labels"], num_classes=2), *color.shape[:2], num_classes=2)
            notes.append("mask outlines: label polygons")
        elif (outlines := _model_outlines(gpath)) is not None:
            masks = outline_masks(outlines, *color.shape[:2])
            notes.append("mask outlines: the model's masks")
        else:
            notes.append("no mask outline: none stored for this view (sunkit segment --save-overlays draws them)")
        geometry = None
        if gpath.is_file():
            geometry = read_view_geometry(gpath).geometry
            notes.append("measured outline and fit")
        else:
            notes.append("no geometry (the view was not measured)")
        image = qc_thumbnail(color, masks=masks, geometry=geometry, intrinsics=intr, max_side_px=max_side_px)
    except (SunkitError, OSError, ValueError) as e:
        logger.warning("row %s: no thumbnail (%s)", row["row"], e)
        return ViewThumbnail(**base, image=None, note=f"no picture: {e}")
    return ViewThumbnail(**base, image=image, note="; ".join(notes))


def run_thumbnails(
    run_dir: str | os.PathLike[str],
    plant_ids,
    *,
    max_side_px: int = 300,
) -> dict[str, list[ViewThumbnail]]:
    """Quality-control thumbnails of the views of some plants of a measurement run.

    Parameters
    ----------
    run_dir : path
        The output folder of ``sunkit measure`` (``provenance.json``, ``geometry/``).
    plant_ids : iterable of str
        Plants to draw, in the order wanted.
    max_side_px : int, keyword-only
        Longer side of each thumbnail, pixels.

    Returns
    -------
    dict of str to list of ViewThumbnail
        Per plant (in ``plant_ids`` order), its views in manifest order; empty when the run has no
        provenance or its manifest is gone (nothing to draw from).
    """
    run = Path(run_dir)
    prov = read_run_provenance(run)
    manifest = _manifest(prov) if prov is not None else None
    if manifest is None:
        return {}
    masks_source = (prov.get("parameters") or {}).get("masks")
    try:
        df = read_samples(manifest, strict=False)
    except (SunkitError, OSError) as e:
        logger.warning("%s: no thumbnails (%s)", manifest, e)
        return {}
    for col in ("labels", "row_error"):
        if col not in df.columns:
            df = df.assign(**{col: ""})
    names = dict(zip(df["row"], _overlay_names(df), strict=True))
    out: dict[str, list[ViewThumbnail]] = {}
    for pid in [str(p) for p in plant_ids]:
        rows = df[(df["plant_id"].astype(str) == pid) & (df["row_error"].fillna("").astype(str) == "")]
        out[pid] = [_thumbnail(r, names[r["row"]], run, manifest, masks_source, max_side_px) for _, r in rows.iterrows()]
    return out
