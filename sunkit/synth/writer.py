"""Generate a synthetic dataset in the data contract (``data_manifests/CONTRACT.md``).

Layout of ``out_dir``::

    captures/p0001_front_color.png   8-bit RGB
    captures/p0001_front_depth.png   uint16, depth_scale 0.001 (mm)
    captures/p0001_front_intrinsics.json
    captures/p0001_front_labels.txt  YOLO-seg (0 disc_surface, 1 disc_edge)
    ... (front and side per plant)
    samples.csv        one row per capture (+ camera, distance_mm, view_angle_deg, ...)
    truth.csv          exact generating diameter_mm / thickness_mm per plant (+ shape extras)
    measurements.csv   three simulated calliper repeats per trait
    synth_params.json  every generator, camera, sensor and calliper parameter

Plant ``i`` draws all its randomness from ``SeedSequence(seed, spawn_key=(i,))``, so a plant does
not depend on how many plants are generated, and the same seed gives the same bytes.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import open3d as o3d
import pandas as pd
from tqdm import tqdm

from sunkit.errors import ValidationError
from sunkit.io import (
    Capture,
    Intrinsics,
    LabelInstance,
    polygons_from_mask,
    write_capture,
    write_labels,
    write_samples,
)
from sunkit.synth.camera import MIXED_WEIGHTS, PRESETS, CameraPreset, ViewPose, choose_preset, sample_view
from sunkit.synth.field import FieldViews, add_field_scene
from sunkit.synth.head import N_SECTORS, HeadParams, sample_head
from sunkit.synth.profiles import Profile, get_profile
from sunkit.synth.render import Lighting, PlantRenderer, RenderOutput, sample_lighting
from sunkit.synth.scene import HEAD_PARTS, Plant, build_plant, head_axis
from sunkit.synth.sensor import DepthSensor, apply_depth_sensor

__all__ = ["CalliperModel", "SynthView", "SynthPlant", "PlantScene", "plant_scene", "synthesize_plant", "generate_dataset",
           "field_view_stats", "VIEWS"]

log = logging.getLogger(__name__)
VIEWS = ("front", "side")


@dataclass(frozen=True)
class CalliperModel:
    """Simulated manual measurement: per-plant operator bias + per-reading error, rounded (mm)."""

    n_repeats: int = 3
    diameter_sd_mm: float = 1.0
    thickness_sd_mm: float = 0.5
    diameter_bias_sd_mm: float = 0.4
    thickness_bias_sd_mm: float = 0.2
    resolution_mm: float = 0.1

    def to_dict(self) -> dict:
        """Plain dict."""
        return dict(self.__dict__)

    def readings(self, rng: np.random.Generator, truth_mm: float, sd_mm: float, bias_sd_mm: float) -> list[float]:
        """``n_repeats`` readings of a length ``truth_mm``."""
        bias = rng.normal(0.0, bias_sd_mm)
        r = truth_mm + bias + rng.normal(0.0, sd_mm, self.n_repeats)
        return [round(float(np.round(x / self.resolution_mm) * self.resolution_mm), 3) for x in r]


@dataclass(frozen=True)
class SynthView:
    """One rendered and sensed view of a plant."""

    view: str
    pose: ViewPose
    preset: CameraPreset
    sensor: DepthSensor
    render: RenderOutput
    depth: np.ndarray  # (H, W) uint16 sensor units
    field: dict | None = None  # field scenes: what the view shows besides the target (field_view_stats)

    def intrinsics(self) -> Intrinsics:
        """The contract intrinsics of this view."""
        p = self.preset
        return Intrinsics(width=p.width, height=p.height, fx=p.fx, fy=p.fy, cx=p.cx, cy=p.cy,
                          depth_scale=self.sensor.depth_scale)

    def head_in_camera(self, plant: Plant) -> tuple[np.ndarray, np.ndarray]:
        """Head centre (3,) mm and head axis (3,) unit in this camera's frame."""
        R = self.pose.R_wc.T
        return R @ (np.zeros(3) - self.pose.C), R @ plant.axis


@dataclass(frozen=True)
class SynthPlant:
    """A generated plant with its views (in memory)."""

    plant_id: str
    plant: Plant
    lighting: Lighting
    views: list
    split: str
    calliper_rng_state: dict


class _Clock:
    """Adds wall-clock laps to a dict (no-op when the dict is None)."""

    def __init__(self, store: dict | None):
        self.store = store
        self.t = time.perf_counter()

    def lap(self, key: str) -> None:
        if self.store is None:
            return
        now = time.perf_counter()
        self.store[key] = self.store.get(key, 0.0) + now - self.t
        self.t = now


@dataclass
class PlantScene:
    """The scene of plant ``index`` before any view is rendered (:func:`plant_scene`).

    ``poses`` are the front and side poses (:data:`VIEWS` order); the three generators are the
    plant's sensor, calliper and split streams, not yet drawn from.
    """

    plant: Plant
    lighting: Lighting
    renderer: PlantRenderer
    preset: CameraPreset
    poses: list
    sensor_rng: np.random.Generator
    calliper_rng: np.random.Generator
    split_rng: np.random.Generator


def plant_scene(seed: int, index: int, *, camera: str = "mixed", profile: str | Profile = "default",
                image_scale: float = 1.0) -> PlantScene:
    """Build plant ``index`` of the dataset with ``seed``: head, pose of both views, scene, light.

    The plant and its poses are those :func:`synthesize_plant` renders (its first step), so a view
    rendered from this scene shows the same plant from the same place. The parameters are
    :func:`synthesize_plant`'s.
    """
    prof = get_profile(profile) if isinstance(profile, str) else profile
    ss = np.random.SeedSequence(int(seed), spawn_key=(int(index),))
    # a field scene draws from a sixth stream: the first five (and so the target plant) are unchanged
    streams = [np.random.default_rng(s) for s in ss.spawn(6 if prof.field_scene else 5)]
    geo, cam, sens, cal, spl = streams[:5]
    head: HeadParams = sample_head(geo, prof)
    axis, tilt = head_axis(geo, prof)
    preset = choose_preset(cam, camera).scaled(image_scale)
    ground_z = -float(cam.uniform(*prof.ground_below_mm))
    extent = head.diameter_mm
    poses = [sample_view(cam, v, axis, preset, prof, extent_mm=extent, ground_z_mm=ground_z) for v in VIEWS]
    dirs = [p.C / np.linalg.norm(p.C) for p in poses]
    plant = build_plant(geo, head, prof, axis=axis, tilt_deg=tilt, ground_z_mm=ground_z, camera_dirs=dirs)
    if prof.field_scene:  # its own random stream: the target plant is that of the same profile without it
        plant = add_field_scene(plant, FieldViews(streams[5], poses, preset), prof)
    light = sample_lighting(cam, prof)
    renderer = PlantRenderer(plant, light, texture_seed=int(geo.integers(0, 2**31)))
    return PlantScene(plant, light, renderer, preset, poses, sens, cal, spl)


def synthesize_plant(seed: int, index: int, *, camera: str = "mixed", profile: str | Profile = "default",
                     image_scale: float = 1.0, split: str | None = None,
                     timings: dict | None = None) -> SynthPlant:
    """Build and render plant ``index`` of the dataset with ``seed``.

    Parameters
    ----------
    seed, index : int
        The plant's randomness is ``SeedSequence(seed, spawn_key=(index,))``.
    camera : str
        ``"d435"``, ``"d455"``, ``"hd"`` or ``"mixed"``.
    profile : str or Profile
    image_scale : float
        Scale the camera image size (tests use 0.25); 1.0 = the real sensor resolution.
    split : str or None
        Fixed split for every plant, or None: ``val`` with probability ``profile.val_fraction``.
    timings : dict or None
        When given, seconds spent per stage are added to it (keys ``scene``, ``render``, ``sensor``).
    """
    clock = _Clock(timings)
    prof = get_profile(profile) if isinstance(profile, str) else profile
    scene = plant_scene(seed, index, camera=camera, profile=prof, image_scale=image_scale)
    sens, cal, spl, preset = scene.sensor_rng, scene.calliper_rng, scene.split_rng, scene.preset
    plant, light, renderer = scene.plant, scene.lighting, scene.renderer
    clock.lap("scene")
    views = []
    for pose in scene.poses:
        sensor = DepthSensor(depth_fx_px=preset.depth_fx_px, baseline_mm=preset.baseline_mm,
                             noise_scale=round(float(sens.uniform(*prof.noise_scale)), 4))
        out = renderer.render(pose, preset, sens, exposure=float(sens.uniform(*prof.exposure)))
        clock.lap("render")
        depth = apply_depth_sensor(out.z_mm, out.cos_incidence, sens, sensor)
        clock.lap("sensor")
        stats = field_view_stats(plant, pose, out, renderer) if prof.field_scene else None
        views.append(SynthView(pose.view, pose, preset, sensor, out, depth, stats))
    if split is None:
        split = "val" if spl.uniform() < prof.val_fraction else "train"
    return SynthPlant(f"p{index + 1:04d}", plant, light, views, split, cal.bit_generator.state)


def field_view_stats(plant: Plant, pose: ViewPose, render: RenderOutput, renderer: PlantRenderer) -> dict:
    """What a field scene shows in one view (the extra ``samples.csv`` columns of a field profile).

    Parameters
    ----------
    plant : Plant
    pose : ViewPose
        The view's camera pose.
    render : RenderOutput
        The view rendered by ``renderer``.
    renderer : PlantRenderer
        The renderer of ``plant`` (its ray-casting scene).

    Returns
    -------
    dict
        ``neighbours_visible``: neighbouring heads with at least max(8, 0.05 % of the image) pixels
        of their head parts; ``neighbours_nearer``: those of them whose centre is nearer this camera
        (smaller camera z) than the target's; ``occluder``: 1 when the leaf placed in front of the
        target's disc was placed for this view, else 0; ``outline_hidden_frac``: the share of the
        target's disc outline (the disc mesh's boundary ring, ``N_SECTORS`` points) whose line of
        sight from the camera is blocked by anything but the target head (neighbours, leaves,
        stems), by one ray per point.
    """
    gid = render.geometry_id
    min_px = max(8, int(0.0005 * gid.size))
    counts = np.bincount(gid[gid >= 0].ravel(), minlength=len(plant.parts))
    R = pose.R_wc.T
    z_t = float((R @ (np.zeros(3) - pose.C))[2])
    visible = [nb for nb in plant.neighbours if counts[list(nb.part_ids)].sum() >= min_px]
    nearer = [nb for nb in visible if float((R @ (nb.centre_mm - pose.C))[2]) < z_t]
    outline = plant.parts[0].vertices[-N_SECTORS:]
    rays = np.empty((len(outline), 6), np.float32)
    rays[:, :3] = pose.C
    rays[:, 3:] = outline - pose.C
    hit = renderer.scene.cast_rays(o3d.core.Tensor(rays), nthreads=1)
    t, g = hit["t_hit"].numpy(), hit["geometry_ids"].numpy().astype(np.int64)
    blocked = (t < 0.995) & ~np.isin(g, np.arange(len(HEAD_PARTS)))
    return {"neighbours_visible": len(visible), "neighbours_nearer": len(nearer),
            "occluder": int(plant.occluder_view == pose.view),
            "outline_hidden_frac": round(float(blocked.mean()), 4)}


def _label_instances(masks: np.ndarray) -> list[LabelInstance]:
    inst = []
    for cls in range(masks.shape[0]):
        for poly in polygons_from_mask(masks[cls]):
            inst.append(LabelInstance(cls, poly))
    return inst


def _write_plant(out: Path, seed: int, index: int, camera: str, profile: str, image_scale: float,
                 split: str | None, timings: dict | None = None) -> tuple[list[dict], dict, dict]:
    """Synthesise plant ``index``, write its captures under ``out/captures``; return its table rows."""
    prof = get_profile(profile)
    cap_dir = out / "captures"
    calliper = CalliperModel()
    sp = synthesize_plant(seed, index, camera=camera, profile=prof, image_scale=image_scale, split=split,
                          timings=timings)
    clock = _Clock(timings)
    h = sp.plant.head
    samples = []
    for v in sp.views:
        stem = f"{sp.plant_id}_{v.view}"
        paths = {k: cap_dir / f"{stem}_{k}.{ext}" for k, ext in
                 (("color", "png"), ("depth", "png"), ("intrinsics", "json"), ("labels", "txt"))}
        write_capture(Capture(v.render.color, v.depth, v.intrinsics(), plant_id=sp.plant_id, view=v.view),
                      paths["color"], paths["depth"], paths["intrinsics"])
        clock.lap("write_png")
        masks = v.render.masks()
        inst = _label_instances(masks)
        write_labels(paths["labels"], inst)
        clock.lap("labels")
        centre, axis_c = v.head_in_camera(sp.plant)
        samples.append({
            "plant_id": sp.plant_id, "view": v.view,
            **{k: str(p) for k, p in paths.items()},
            "split": sp.split, "camera": v.preset.name, "width": v.preset.width, "height": v.preset.height,
            "distance_mm": round(v.pose.distance_mm, 1), "view_angle_deg": round(v.pose.view_angle_deg, 2),
            "head_x_mm": round(float(centre[0]), 2), "head_y_mm": round(float(centre[1]), 2),
            "head_z_mm": round(float(centre[2]), 2), "axis_x": round(float(axis_c[0]), 5),
            "axis_y": round(float(axis_c[1]), 5), "axis_z": round(float(axis_c[2]), 5),
            "noise_scale": v.sensor.noise_scale,
            "disc_px": int(masks[0].sum()), "edge_px": int(masks[1].sum()),
            "edge_fragments": sum(1 for x in inst if x.cls == 1),
            **(v.field or {}),
        })
    truth = {
        "plant_id": sp.plant_id, "diameter_mm": h.diameter_mm, "thickness_mm": h.thickness_mm,
        "minor_diameter_mm": round(2.0 * h.b_mm, 4), "ellipticity": h.axis_ratio,
        "tilt_deg": round(sp.plant.tilt_deg, 3), "roll_deg": round(sp.plant.roll_deg, 3),
        "dome_mm": h.dome_mm, "band_taper": round(h.band_taper, 5),
        "back_depth_mm": round(h.back_depth_mm, 3), "n_petals": h.n_petals,
        "petal_length_mm": round(h.petal_length_mm, 3), "petal_droop_deg": round(h.petal_droop_deg, 3),
        "petal_inset_mm": round(h.petal_inset_mm, 3), "n_bracts": h.n_bracts,
        "camera": sp.views[0].preset.name, "split": sp.split,
    }
    cal = np.random.default_rng()
    cal.bit_generator.state = sp.calliper_rng_state
    d = calliper.readings(cal, h.diameter_mm, calliper.diameter_sd_mm, calliper.diameter_bias_sd_mm)
    t = calliper.readings(cal, h.thickness_mm, calliper.thickness_sd_mm, calliper.thickness_bias_sd_mm)
    meas = {"plant_id": sp.plant_id, **{f"diameter_mm_{k + 1}": x for k, x in enumerate(d)},
            **{f"thickness_mm_{k + 1}": x for k, x in enumerate(t)}}
    return samples, truth, meas


def _write_plant_star(args: tuple) -> tuple[list[dict], dict, dict]:
    return _write_plant(*args)


def generate_dataset(out_dir: str | Path, *, n_plants: int, seed: int, camera: str = "mixed",
                     profile: str = "default", progress: bool = True, split: str | None = None,
                     image_scale: float = 1.0, first_plant: int = 0, workers: int = 1) -> Path:
    """Write a synthetic dataset (captures, samples.csv, truth.csv, measurements.csv, synth_params.json).

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created; existing files of the same names are overwritten).
    n_plants : int
        Number of plants (two captures each: front and side).
    seed : int
        Master seed; the same arguments give the same bytes (whatever ``workers`` is).
    camera : str
        ``"d435"`` (640x480), ``"d455"`` (848x480), ``"hd"`` (1280x720) or ``"mixed"`` (drawn per plant).
    profile : str
        Parameter ranges: ``"default"``, ``"easy"``, ``"hard"`` or ``"field"`` (neighbouring heads and
        leaves in front of the target; :mod:`sunkit.synth.scene`), :data:`sunkit.synth.PROFILES`.
    progress : bool
        Show a tqdm progress bar.
    split : str or None
        Write this split (``train``, ``val``, ``test``) for every capture; None draws ``train``/``val``
        per plant (``val`` with probability ``profile.val_fraction``).
    image_scale : float
        Scale the camera images (e.g. 0.25 for fast tests); 1.0 = real sensor sizes.
    first_plant : int
        Index of the first plant (plant ids continue from it), to split generation into chunks.
    workers : int
        Processes rendering plants in parallel (spawned; 1 = this process).

    Returns
    -------
    Path
        ``out_dir / "samples.csv"``.
    """
    if int(n_plants) < 1:
        raise ValidationError(f"n_plants: expected >= 1, got {n_plants}")
    if split is not None and split not in ("train", "val", "test"):
        raise ValidationError(f"split: expected train, val, test or None, got {split!r}")
    prof = get_profile(profile)
    if camera != "mixed" and camera not in PRESETS:
        raise ValidationError(f"camera: expected one of {sorted(PRESETS) + ['mixed']}, got {camera!r}")
    out = Path(out_dir)
    (out / "captures").mkdir(parents=True, exist_ok=True)
    calliper = CalliperModel()
    jobs = [(out, int(seed), i, camera, profile, float(image_scale), split)
            for i in range(first_plant, first_plant + int(n_plants))]
    bar = tqdm(total=len(jobs), disable=not progress, desc="synth", unit="plant")
    if int(workers) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(int(workers), mp_context=mp.get_context("spawn")) as ex:
            results = []
            for r in ex.map(_write_plant_star, jobs):
                results.append(r)
                bar.update(1)
    else:
        results = []
        for job in jobs:
            results.append(_write_plant(*job))
            bar.update(1)
    bar.close()
    samples = [row for r in results for row in r[0]]
    truth = [r[1] for r in results]
    meas = [r[2] for r in results]
    samples_csv = out / "samples.csv"
    write_samples(pd.DataFrame(samples), samples_csv)
    pd.DataFrame(truth).to_csv(out / "truth.csv", index=False, lineterminator="\n")
    pd.DataFrame(meas).to_csv(out / "measurements.csv", index=False, lineterminator="\n")
    params = {
        "generator": {"n_plants": int(n_plants), "seed": int(seed), "camera": camera, "profile": profile,
                      "split": split, "image_scale": image_scale, "first_plant": first_plant},
        "seeding": "plant i uses numpy SeedSequence(seed, spawn_key=(i,)) spawned into 5 streams: "
                   "geometry, camera+light, sensor, calliper, split" + (
                       "; a sixth stream draws the field scene (neighbouring heads, leaf in front)"
                       if prof.field_scene else ""),
        "profile": prof.to_dict(),
        "cameras": {k: p.to_dict() for k, p in PRESETS.items()},
        "mixed_weights": MIXED_WEIGHTS,
        "depth_sensor_defaults": DepthSensor().to_dict(),
        "depth_sensor_note": "per capture: depth_fx_px and baseline_mm from the camera preset, noise_scale "
                             "in samples.csv; axial RMS = noise_scale * z^2 * subpixel_px / (depth_fx_px * baseline_mm)",
        "calliper": calliper.to_dict(),
        "truth": "diameter_mm = major axis of the elliptical disc outline (its maximum boundary diameter); "
                 "thickness_mm = axial height of the rim band; both exact generating values",
        "sunkit_version": _version(),
    }
    (out / "synth_params.json").write_text(json.dumps(params, indent=2, sort_keys=True) + "\n")
    log.info("wrote %d plants to %s", n_plants, out)
    return samples_csv


def _version() -> str:
    from sunkit import __version__

    return __version__
