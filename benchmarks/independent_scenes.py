"""Independent RGB-D sunflower-head scenes, to check sunkit.measure beyond one generator.

Written separately from ``sunkit.synth`` (different shapes, cameras and noise): a head is a disc
with a non-quadric dome (cosine profile) over an elliptical outline, a slightly barrel-shaped and
tapered rim band, a rounded back, flat two-segment petal quads that overlap the disc margin and
hang over the band, and triangular bracts over the lower band; a far background plane. Cameras:
Azure-Kinect-like 1024x768 (fx 505), ZED-like 1280x720 (fx 700) and a 640x480 (fx 600) sensor at
0.4-1.1 m. Depth noise: a time-of-flight model (noise linear in depth, mixed pixels at edges) or a
stereo model (noise quadratic in depth, spatially smoothed, foreground fattening at edges), plus
grazing-angle and random dropouts. Labels come from the ray-cast geometry (pixel centres):
class 0 = disc surface, class 1 = band; petals and bracts excluded.

Usage (accuracy of ``measure_view`` + ``fuse_plant`` on N plants)::

    .venv/bin/python benchmarks/independent_scenes.py --plants 40 --seed 1
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

CAMERAS = {
    # name: (width, height, fx, noise model)
    "kinect": (1024, 768, 505.0, "tof"),
    "zed": (1280, 720, 700.0, "stereo"),
    "d435": (640, 480, 600.0, "stereo"),
}


@dataclass
class Scene:
    capture: object
    masks: np.ndarray
    diameter_mm: float
    thickness_mm: float
    view: str
    camera: str


def _grid_mesh(P: np.ndarray, wrap: bool) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of a (n_u, n_v, 3) vertex grid (u wraps around when ``wrap``)."""
    nu, nv = P.shape[:2]
    idx = np.arange(nu * nv).reshape(nu, nv)
    us = np.arange(nu) if wrap else np.arange(nu - 1)
    a = idx[us, :-1]
    b = idx[(us + 1) % nu, :-1]
    c = idx[(us + 1) % nu, 1:]
    d = idx[us, 1:]
    tri = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return P.reshape(-1, 3), tri


def _head_parts(rng: np.random.Generator, a: float, b: float, T: float):
    phi = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    dome = rng.uniform(-0.03, 0.1) * a
    rho = np.linspace(0, 1, 40)
    rr, pp = np.meshgrid(rho, phi)  # (256, 40)
    disc = np.stack([a * rr * np.cos(pp), b * rr * np.sin(pp), dome * np.cos(np.pi / 2 * rr)], -1)
    bulge, taper = rng.uniform(0, 0.015), rng.uniform(0, 0.04)
    h = np.linspace(0, 1, 16)
    pp2, hh = np.meshgrid(phi, h, indexing="ij")
    sc = 1 + bulge * np.sin(np.pi * hh) - taper * hh
    band = np.stack([a * sc * np.cos(pp2), b * sc * np.sin(pp2), -T * hh], -1)
    depth = rng.uniform(0.2, 0.4) * a
    tt = np.linspace(0, 1, 12)
    pp3, t3 = np.meshgrid(phi, tt, indexing="ij")
    sc3 = (1 - taper) * np.cos(t3 * np.pi / 2) * 0.9 + 0.1
    back = np.stack([a * sc3 * np.cos(pp3), b * sc3 * np.sin(pp3), -T - depth * np.sin(t3 * np.pi / 2)], -1)
    parts = {"disc": _grid_mesh(disc, True), "band": _grid_mesh(band, True), "back": _grid_mesh(back, True)}
    # petals: two planar segments each, from inside the margin outwards, drooping over the band
    quads = []
    n_pet = int(rng.integers(14, 36))
    length = rng.uniform(0.15, 0.4) * 2 * a
    droop = np.radians(rng.uniform(0, 110))
    for k in range(n_pet):
        if rng.uniform() < 0.1:
            continue
        ang = 2 * np.pi * k / n_pet + rng.normal(0, 0.04)
        inset = rng.uniform(0, 10)
        er = np.array([np.cos(ang), np.sin(ang) * b / a, 0.0])
        er /= np.linalg.norm(er)
        et = np.array([-er[1], er[0], 0.0])
        base = np.array([a * np.cos(ang), b * np.sin(ang), 0.0]) - inset * er
        base[2] = 1.0 + max(dome, 0) * 0.05
        elev = np.radians(rng.uniform(-15, 20))
        w = rng.uniform(0.2, 0.35) * length
        d1 = np.cos(elev) * er + np.sin(elev) * np.array([0, 0, 1.0])
        mid = base + 0.45 * length * d1
        e2 = elev - droop * rng.uniform(0.6, 1.2)
        d2 = np.cos(e2) * er + np.sin(e2) * np.array([0, 0, 1.0])
        tip = mid + 0.55 * length * d2
        pts = [base - 0.12 * w * et, base + 0.12 * w * et, mid + 0.5 * w * et, mid - 0.5 * w * et,
               tip + 0.2 * w * et, tip - 0.2 * w * et]
        quads.append(np.array(pts))
    if quads:
        V = np.concatenate(quads)
        off = 6 * np.arange(len(quads))[:, None]
        F = np.concatenate([np.array([[0, 1, 2], [0, 2, 3], [3, 2, 4], [3, 4, 5]]) + o for o in off])
        parts["petals"] = (V, F)
    # bracts: triangles standing off the band, covering its lower part
    tris = []
    n_br = int(rng.integers(18, 40))
    for k in range(n_br):
        ang = 2 * np.pi * (k + rng.uniform(-0.3, 0.3)) / n_br
        cover = rng.uniform(0.05, 0.6) if rng.uniform() > 0.1 else rng.uniform(0.9, 1.1)
        gap = rng.uniform(1.0, 4.0)
        er = np.array([np.cos(ang), np.sin(ang) * b / a, 0.0])
        er /= np.linalg.norm(er)
        et = np.array([-er[1], er[0], 0.0])
        r0 = np.array([a * np.cos(ang), b * np.sin(ang), 0.0]) * (1 - taper)
        half = rng.uniform(0.3, 0.6) * np.pi * 2 * a / n_br
        p0 = r0 * 0.9 + np.array([0, 0, -T - 0.3 * depth]) + gap * er - half * et
        p1 = r0 * 0.9 + np.array([0, 0, -T - 0.3 * depth]) + gap * er + half * et
        p2 = r0 + np.array([0, 0, -T + cover * T]) + gap * er
        tris.append(np.array([p0, p1, p2]))
    V = np.concatenate(tris)
    parts["bracts"] = (V, np.arange(len(V)).reshape(-1, 3))
    return parts


def _rot_from_z(axis: np.ndarray) -> np.ndarray:
    z = axis / np.linalg.norm(axis)
    x = np.cross([0.0, 0.0, 1.0], z) if abs(z[2]) < 0.95 else np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], 1)


def _noise(z: np.ndarray, cos_inc: np.ndarray, model: str, rng: np.random.Generator) -> np.ndarray:
    valid = np.isfinite(z)
    zz = np.where(valid, z, 0.0)
    H, W = z.shape
    if model == "tof":
        sigma = 0.8 + 0.0015 * zz
        out = zz + sigma * rng.standard_normal((H, W))
        # mixed pixels: average of both sides at depth edges
        zmax = cv2.dilate(np.where(valid, zz, 5e3).astype(np.float32), np.ones((3, 3), np.uint8))
        zmin = cv2.erode(np.where(valid, zz, 5e3).astype(np.float32), np.ones((3, 3), np.uint8))
        edge = valid & ((zmax - zmin) > 30)
        mix = edge & (rng.uniform(size=(H, W)) < 0.7)
        out = np.where(mix, 0.5 * (zmax + zmin), out)
    else:
        sigma = 2.5e-6 * zz**2
        n = cv2.blur(rng.standard_normal((H, W)), (5, 5)) * 5 * 0.7 + rng.standard_normal((H, W)) * 0.7
        out = zz + sigma * n
        # edge fattening: the nearer surface bleeds 1 px over the farther one
        fat = cv2.erode(np.where(valid, out, 5e3).astype(np.float32), np.ones((3, 3), np.uint8))
        grow = valid & (out - fat > 30) & (rng.uniform(size=(H, W)) < 0.6)
        out = np.where(grow, fat, out)
    drop = (cos_inc < np.cos(np.radians(rng.uniform(74, 82)))) | (rng.uniform(size=(H, W)) < 0.01)
    ok = valid & ~drop
    return np.where(ok, np.clip(np.rint(out), 1, 65535), 0).astype(np.uint16)


def make_scene(
    rng: np.random.Generator,
    *,
    view: str,
    camera: str | None = None,
    diameter_mm: tuple[float, float] = (100.0, 300.0),
    distance_mm: tuple[float, float] = (400.0, 1100.0),
    head: dict | None = None,
) -> Scene:
    """Ray-cast one capture of a random head (or of ``head``: dict a, b, T, axis, seed)."""
    import open3d as o3d

    from sunkit.io import Capture, Intrinsics

    camera = camera or str(rng.choice(list(CAMERAS)))
    W, H, f, model = CAMERAS[camera]
    if head is None:
        d = rng.uniform(*diameter_mm)
        ratio = rng.uniform(0.92, 1.0)
        T = min(rng.uniform(10, 65), 0.45 * d)
        tilt = np.radians(rng.uniform(-60, 25))
        az = rng.uniform(0, 2 * np.pi)
        axis = np.array([np.cos(tilt) * np.cos(az), np.cos(tilt) * np.sin(az), np.sin(tilt)])
        head = dict(a=d / 2, b=d / 2 * ratio, T=T, axis=axis, seed=int(rng.integers(1 << 30)))
    a, b, T, axis = head["a"], head["b"], head["T"], np.asarray(head["axis"], float)
    hr = np.random.default_rng(head["seed"])
    parts = _head_parts(hr, a, b, T)
    R_h = _rot_from_z(axis)  # head frame -> world (z up)
    # camera direction from the head
    perp = np.cross(axis, [0.0, 0.0, 1.0])
    perp = perp / np.linalg.norm(perp) if np.linalg.norm(perp) > 1e-6 else np.array([1.0, 0, 0])
    perp = np.cos(rng.uniform(0, 2 * np.pi)) * perp + np.sin(rng.uniform(-0.4, 0.4)) * np.cross(axis, perp)
    perp /= np.linalg.norm(perp)
    if view == "front":
        off = np.radians(rng.uniform(0, 30))
        u = np.cos(off) * axis + np.sin(off) * perp
    else:
        beta = np.radians(rng.uniform(0, 30))
        u = np.cos(beta) * perp + np.sin(beta) * axis
    dist = rng.uniform(*distance_mm)
    dist = max(dist, f * 2 * a * 1.15 / (0.9 * min(W, H)))
    C = u * dist
    z = -u
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0, 0])
    y = np.cross(z, x)
    roll = np.radians(rng.uniform(-10, 10))
    x, y = np.cos(roll) * x + np.sin(roll) * y, -np.sin(roll) * x + np.cos(roll) * y
    R_wc = np.stack([x, y, z], 1)
    cx, cy = (W - 1) / 2 + rng.uniform(-5, 5), (H - 1) / 2 + rng.uniform(-5, 5)
    scene = o3d.t.geometry.RaycastingScene()
    ids = {}
    for name, (V, F) in parts.items():
        Vw = V @ R_h.T
        ids[name] = scene.add_triangles(o3d.core.Tensor(Vw.astype(np.float32)), o3d.core.Tensor(F.astype(np.uint32)))
    # background plane far behind the head
    bg_c = -u * 1500.0
    e1, e2 = x * 5000, y * 5000
    Vb = np.array([bg_c - e1 - e2, bg_c + e1 - e2, bg_c + e1 + e2, bg_c - e1 + e2])
    scene.add_triangles(o3d.core.Tensor(Vb.astype(np.float32)), o3d.core.Tensor(np.array([[0, 1, 2], [0, 2, 3]], np.uint32)))
    uu, vv = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    dcam = np.stack([(uu - cx) / f, (vv - cy) / f, np.ones_like(uu)], -1).reshape(-1, 3)
    dw = dcam @ R_wc.T
    rays = np.concatenate([np.broadcast_to(C, dw.shape), dw], 1).astype(np.float32)
    out = scene.cast_rays(o3d.core.Tensor(rays))
    t = out["t_hit"].numpy().reshape(H, W).astype(np.float64)  # = z depth (ray z component 1)
    gid = out["geometry_ids"].numpy().reshape(H, W)
    nrm = out["primitive_normals"].numpy().reshape(H, W, 3)
    dn = dw.reshape(H, W, 3) / np.linalg.norm(dw.reshape(H, W, 3), axis=-1, keepdims=True)
    cos_inc = np.abs((nrm * dn).sum(-1))
    depth = _noise(np.where(np.isfinite(t), t, np.nan), cos_inc, model, rng)
    masks = np.stack([gid == ids["disc"], gid == ids["band"]])
    color = np.zeros((H, W, 3), np.uint8)
    color[masks[0]] = (90, 50, 20)
    color[masks[1]] = (70, 120, 30)
    intr = Intrinsics(width=W, height=H, fx=f, fy=f, cx=cx, cy=cy, depth_scale=0.001)
    cap = Capture(color, depth, intr, view=view)
    return Scene(cap, masks, 2 * a, T, view, camera)


def make_pair(rng: np.random.Generator, plant_id: str, *, camera: str | None = None) -> list[Scene]:
    """Front and side captures of one random head."""
    from dataclasses import replace

    d = rng.uniform(100, 300)
    ratio = rng.uniform(0.92, 1.0)
    T = min(rng.uniform(10, 65), 0.45 * d)
    tilt = np.radians(rng.uniform(-60, 25))
    az = rng.uniform(0, 2 * np.pi)
    axis = np.array([np.cos(tilt) * np.cos(az), np.cos(tilt) * np.sin(az), np.sin(tilt)])
    head = dict(a=d / 2, b=d / 2 * ratio, T=T, axis=axis, seed=int(rng.integers(1 << 30)))
    cam = camera or str(rng.choice(list(CAMERAS)))
    out = []
    for view in ("front", "side"):
        sc = make_scene(rng, view=view, camera=cam, head=head)
        sc.capture = replace(sc.capture, plant_id=plant_id)
        out.append(sc)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plants", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--camera", default=None, choices=[None, *CAMERAS])
    ap.add_argument("--fuse", default="mean")
    ap.add_argument("--save", type=Path, default=None, help="write the per-plant table here")
    ap.add_argument("--dump", type=int, default=None, help="pickle the scenes of this plant index (debugging)")
    ap.add_argument("--config", default=None, help="JSON dict of MeasureConfig overrides")
    args = ap.parse_args(argv)
    import json

    import pandas as pd

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from accuracy_measure import DIAMETER_EDGES, THICKNESS_EDGES, interval_table

    from sunkit.measure import MeasureConfig, fuse_plant, measure_view

    config = MeasureConfig(**json.loads(args.config)) if args.config else None

    rng = np.random.default_rng(args.seed)
    rows = []
    for i in range(args.plants):
        pid = f"q{i:04d}"
        scenes = make_pair(rng, pid, camera=args.camera)
        if args.dump == i:
            import pickle

            with open(f"independent_scene_{i}.pkl", "wb") as fh:
                pickle.dump([(s.capture, s.masks, s.view, s.diameter_mm, s.thickness_mm) for s in scenes], fh)
        views = [measure_view(s.capture, s.masks, view=s.view, config=config) for s in scenes]
        pm = fuse_plant(views, fuse=args.fuse, plant_id=pid)
        rows.append(dict(pm.to_dict(), diameter_mm_true=scenes[0].diameter_mm, thickness_mm_true=scenes[0].thickness_mm,
                         camera=scenes[0].camera, failed=";".join(v.error for v in views if not v.ok)))
    df = pd.DataFrame(rows)
    y = df.diameter_mm_true.to_numpy()
    tab = interval_table("diameter", y, df.diameter_mm.to_numpy(), DIAMETER_EDGES)
    tab += interval_table("diameter_front", y, df.diameter_front_mm.to_numpy(), DIAMETER_EDGES)
    tab += interval_table("diameter_side", y, df.diameter_side_mm.to_numpy(), DIAMETER_EDGES)
    tab += interval_table("thickness", df.thickness_mm_true.to_numpy(), df.thickness_mm.to_numpy(), THICKNESS_EDGES)
    pd.set_option("display.width", 160)
    print(f"independent scenes: {args.plants} plants, seed {args.seed}, cameras {sorted(df.camera.unique())}, "
          f"{(df.failed != '').sum()} plants with a failed view")
    print(pd.DataFrame(tab).to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    df["t_err_pct"] = 100 * (df.thickness_mm / df.thickness_mm_true - 1)
    worst = df.reindex(df.t_err_pct.abs().sort_values(ascending=False).index).head(5)
    print("largest thickness errors:")
    print(worst[["plant_id", "camera", "thickness_mm", "thickness_mm_true", "t_err_pct", "diameter_side_mm",
                 "diameter_mm_true", "flags"]].to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    if args.save:
        args.save.mkdir(parents=True, exist_ok=True)
        df.to_csv(args.save / "plants.csv", index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
