"""Side-view zoom crops for the disc-edge model: many distinct scenes, each rendered once.

The two-pass predictor segments the disc edge in a square crop that its first pass places around
the head of a side view. The edge model is trained on such crops only. Rendering the whole image
to cut a crop from it wastes most of the rays, so a crop is rendered directly: plant ``index`` of
``seed`` is built exactly as :func:`sunkit.synth.writer.synthesize_plant` builds it (same head,
same side pose), the head's disc and band are projected to find its box, and only the pixels of
a square window around that box are ray-cast, at the camera's own resolution. The colour sensor
is that of the whole image (vignetting, blur and noise scaled to the whole frame), so a crop looks
as the same pixels of a full capture would.

The window's side is ``U(*margin)`` times the long side of the head box and its centre is shifted
by ``U(-jitter, jitter)`` of the side, as :func:`sunkit.seg.augment.zoom_sample` draws its crops;
where the window leaves the image it is filled with grey 114 as
:func:`sunkit.seg.letterbox.crop_square` fills it.

A crop set is a folder in the data contract: ``samples.csv`` (one ``side`` capture per plant,
``color``, ``depth`` and ``labels`` files of the crop, ``thickness_mm`` and ``diameter_mm`` of the
plant) plus the files under ``crops/``. Thin rims are over-represented on request
(``thin_keep``): a plant whose rim is at least ``thin_mm`` thick is kept with probability
``thick_keep``; the choice is a function of ``(seed, index)`` only, so a set of ``n`` crops is
the first ``n`` of any larger set with the same arguments.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from sunkit.errors import ValidationError
from sunkit.io import (
    Capture,
    Intrinsics,
    LabelInstance,
    polygons_from_mask,
    read_samples,
    write_capture,
    write_labels,
    write_samples,
)
from sunkit.synth.head import sample_head
from sunkit.synth.profiles import get_profile
from sunkit.synth.render import BAND_ID, DISC_ID
from sunkit.synth.sensor import DepthSensor, apply_depth_sensor
from sunkit.synth.writer import VIEWS, plant_scene

__all__ = [
    "CropSpec", "SideCrop", "head_box_px", "keep_plant", "synthesize_side_crop", "write_crop_set",
]

log = logging.getLogger(__name__)
_SIDE = VIEWS.index("side")
_GREY = 114


@dataclass(frozen=True)
class CropSpec:
    """How crops are drawn.

    Parameters
    ----------
    seed : int
        Master seed of the plants (plant ``i`` as in :func:`sunkit.synth.writer.synthesize_plant`).
    camera : str
        ``"d435"``, ``"d455"``, ``"hd"`` or ``"mixed"``.
    profile : str
        Generator profile (:mod:`sunkit.synth.profiles`).
    margin : (float, float)
        Range of the window side as a multiple of the head box's long side.
    jitter : float
        Range of the window-centre shift as a fraction of the side.
    thin_mm : float
        Rims thinner than this are always kept.
    thick_keep : float
        Probability of keeping a plant whose rim is at least ``thin_mm`` thick (1 keeps all).
    """

    seed: int = 0
    camera: str = "mixed"
    profile: str = "default"
    margin: tuple[float, float] = (1.15, 1.75)
    jitter: float = 0.08
    thin_mm: float = 28.0
    thick_keep: float = 1.0

    def __post_init__(self):
        if not 1.0 <= self.margin[0] <= self.margin[1]:
            raise ValidationError(f"margin: expected 1 <= low <= high, got {self.margin!r}")
        if not 0.0 <= self.jitter < 0.5:
            raise ValidationError(f"jitter: expected a fraction in [0, 0.5), got {self.jitter!r}")
        if not 0.0 < self.thick_keep <= 1.0:
            raise ValidationError(f"thick_keep: expected a probability in (0, 1], got {self.thick_keep!r}")
        get_profile(self.profile)

    def to_dict(self) -> dict:
        """Plain dict (tuples as lists)."""
        d = asdict(self)
        d["margin"] = list(self.margin)
        return d


@dataclass(frozen=True)
class SideCrop:
    """One rendered crop.

    Attributes
    ----------
    color : (S, S, 3) uint8
        RGB crop (grey 114 outside the camera image).
    depth : (S, S) uint16
        Sensor depth in the camera's depth units (0 = none; also outside the image).
    masks : (2, S, S) bool
        Label masks ``[disc_surface, disc_edge]``.
    origin : (int, int)
        Image pixel ``(x0, y0)`` of the crop's top-left pixel.
    intrinsics : Intrinsics
        Of the crop (principal point moved by ``-origin``; width = height = S).
    thickness_mm, diameter_mm : float
        The plant's exact rim thickness and disc diameter.
    camera : str
        The camera preset's name.
    distance_mm : float
        Distance of the side camera from the head centre.
    """

    color: np.ndarray
    depth: np.ndarray
    masks: np.ndarray
    origin: tuple[int, int]
    intrinsics: Intrinsics
    thickness_mm: float
    diameter_mm: float
    camera: str
    distance_mm: float


def keep_plant(spec: CropSpec, index: int) -> bool:
    """Whether plant ``index`` belongs to the crop set (thin rims over-represented): a function of
    ``spec.seed``, ``index`` and the plant's rim thickness only."""
    if spec.thick_keep >= 1.0:
        return True
    ss = np.random.SeedSequence(int(spec.seed), spawn_key=(int(index),))
    geo = np.random.default_rng(ss.spawn(5)[0])
    head = sample_head(geo, get_profile(spec.profile))
    if head.thickness_mm < spec.thin_mm:
        return True
    pick = np.random.default_rng((int(spec.seed), int(index), 0x5EED)).uniform()
    return bool(pick < spec.thick_keep)


def head_box_px(vertices_cam_mm: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """Box ``(4,)`` xyxy px of camera-frame points ``(N, 3)`` mm (z > 0) projected by a pinhole."""
    v = np.asarray(vertices_cam_mm, dtype=np.float64)
    z = np.maximum(v[:, 2], 1.0)
    u, w = fx * v[:, 0] / z + cx, fy * v[:, 1] / z + cy
    return np.array([u.min(), w.min(), u.max(), w.max()])


def synthesize_side_crop(spec: CropSpec, index: int) -> SideCrop:
    """Render the side-view crop of plant ``index`` (see the module docstring).

    Returns
    -------
    SideCrop
    """
    scene = plant_scene(spec.seed, index, camera=spec.camera, profile=spec.profile)
    pose, preset, sens = scene.poses[_SIDE], scene.preset, scene.sensor_rng
    rng = np.random.default_rng((int(spec.seed), int(index), 0xC209))
    head = np.concatenate([scene.plant.parts[DISC_ID].vertices, scene.plant.parts[BAND_ID].vertices])
    cam = (head - pose.C) @ pose.R_wc  # [n, 3] camera frame, R_wc.T @ (X - C) row-wise
    box = head_box_px(cam, preset.fx, preset.fy, preset.cx, preset.cy)
    side = max(box[2] - box[0], box[3] - box[1], 8.0) * rng.uniform(*spec.margin)
    cx = (box[0] + box[2]) / 2 + rng.uniform(-spec.jitter, spec.jitter) * side
    cy = (box[1] + box[3]) / 2 + rng.uniform(-spec.jitter, spec.jitter) * side
    s = max(1, int(round(side)))
    x0, y0 = int(round(cx - s / 2)), int(round(cy - s / 2))
    sx0, sy0 = max(x0, 0), max(y0, 0)
    sx1, sy1 = min(x0 + s, preset.width), min(y0 + s, preset.height)
    color = np.full((s, s, 3), _GREY, np.uint8)
    depth = np.zeros((s, s), np.uint16)
    masks = np.zeros((2, s, s), bool)
    prof = get_profile(spec.profile)
    sensor = DepthSensor(depth_fx_px=preset.depth_fx_px, baseline_mm=preset.baseline_mm,
                         noise_scale=round(float(sens.uniform(*prof.noise_scale)), 4))
    if sx1 > sx0 and sy1 > sy0:
        window = (sx0, sy0, sx1 - sx0, sy1 - sy0)
        out = scene.renderer.render(pose, preset, sens, exposure=float(sens.uniform(*prof.exposure)), window=window)
        inside = (slice(sy0 - y0, sy1 - y0), slice(sx0 - x0, sx1 - x0))
        color[inside] = out.color
        depth[inside] = apply_depth_sensor(out.z_mm, out.cos_incidence, sens, sensor)
        masks[(slice(None), *inside)] = out.masks()
    intr = Intrinsics(width=s, height=s, fx=preset.fx, fy=preset.fy, cx=preset.cx - x0, cy=preset.cy - y0,
                      depth_scale=sensor.depth_scale)
    h = scene.plant.head
    return SideCrop(color, depth, masks, (x0, y0), intr, float(h.thickness_mm), float(h.diameter_mm),
                    preset.name, float(pose.distance_mm))


def _write_one(out: Path, spec: CropSpec, index: int) -> dict:
    crop = synthesize_side_crop(spec, index)
    stem = f"p{index + 1:06d}_side"
    paths = {k: out / "crops" / f"{stem}_{k}.{ext}" for k, ext in
             (("color", "png"), ("depth", "png"), ("intrinsics", "json"), ("labels", "txt"))}
    write_capture(Capture(crop.color, crop.depth, crop.intrinsics, plant_id=f"p{index + 1:06d}", view="side"),
                  paths["color"], paths["depth"], paths["intrinsics"])
    inst = [LabelInstance(c, poly) for c in range(2) for poly in polygons_from_mask(crop.masks[c])]
    write_labels(paths["labels"], inst)
    return {"plant_id": f"p{index + 1:06d}", "view": "side", **{k: str(p) for k, p in paths.items()},
            "split": "train", "index": int(index), "camera": crop.camera, "side_px": int(crop.color.shape[0]),
            "origin_x": crop.origin[0], "origin_y": crop.origin[1], "distance_mm": round(crop.distance_mm, 1),
            "thickness_mm": round(crop.thickness_mm, 4), "diameter_mm": round(crop.diameter_mm, 4),
            "disc_px": int(crop.masks[0].sum()), "edge_px": int(crop.masks[1].sum())}


def _write_one_star(args: tuple) -> dict:
    return _write_one(*args)


def write_crop_set(out_dir: str | Path, n_crops: int, spec: CropSpec, *, first_index: int = 0,
                   progress: bool = True, chunk: int = 250, workers: int = 1) -> Path:
    """Write (or complete) a crop set of ``n_crops`` kept plants from index ``first_index`` on.

    Resumable: the rows already in ``out_dir/samples.csv`` are kept and generation goes on after
    the last index written (``samples.csv`` is rewritten every ``chunk`` crops); a set that already
    holds ``n_crops`` or more is left unchanged.

    Parameters
    ----------
    out_dir : str or Path
        The crop set's folder (``samples.csv``, ``crop_spec.json``, ``crops/``).
    n_crops : int
        Crops the set holds when this returns.
    spec : CropSpec
        How they are drawn; a folder written with another spec raises :class:`ValidationError`.
    first_index : int, keyword-only
        Plant index of a new set's first candidate.
    progress : bool, keyword-only
        Show a progress bar.
    chunk : int, keyword-only
        Crops rendered between two writes of ``samples.csv``.
    workers : int, keyword-only
        Processes rendering crops in parallel (spawned); the files and rows do not depend on it.

    Returns
    -------
    Path
        ``out_dir / "samples.csv"``.
    """
    if int(n_crops) < 1:
        raise ValidationError(f"n_crops: expected >= 1, got {n_crops}")
    if int(workers) < 1:
        raise ValidationError(f"workers: expected >= 1, got {workers}")
    out = Path(out_dir)
    (out / "crops").mkdir(parents=True, exist_ok=True)
    csv = out / "samples.csv"
    rows = read_samples(csv).drop(columns="row").to_dict("records") if csv.is_file() else []
    spec_file = out / "crop_spec.json"
    if spec_file.is_file() and json.loads(spec_file.read_text()) != spec.to_dict():
        raise ValidationError(f"{spec_file}: written with another CropSpec; expected {spec.to_dict()}")
    spec_file.write_text(json.dumps(spec.to_dict(), indent=2, sort_keys=True) + "\n")
    index = int(rows[-1]["index"]) + 1 if rows else int(first_index)
    bar = tqdm(total=int(n_crops), initial=min(len(rows), int(n_crops)), disable=not progress, desc="crops")
    pool = None
    if int(workers) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(int(workers), mp_context=mp.get_context("spawn"))
    try:
        while len(rows) < int(n_crops):
            todo = []  # the next kept plants, at most one chunk
            while len(todo) < min(int(chunk), int(n_crops) - len(rows)):
                if keep_plant(spec, index):
                    todo.append((out, spec, index))
                index += 1
            made = pool.map(_write_one_star, todo) if pool is not None else map(_write_one_star, todo)
            for row in made:
                rows.append(row)
                bar.update(1)
            write_samples(pd.DataFrame(rows), csv)
    finally:
        if pool is not None:
            pool.shutdown()
        bar.close()
    if not csv.is_file():
        write_samples(pd.DataFrame(rows), csv)
    return csv  # a set already larger than n_crops is left as it is
