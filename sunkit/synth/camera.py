"""Camera presets (pinhole intrinsics of real RGB-D sensors) and view poses.

World frame: z up, millimetres, head centre at the origin. Camera frame: x right, y down,
z forward (OpenCV). A pose is ``R_wc`` (columns = camera axes in world coordinates) and the
camera centre ``C`` in world mm; a world point X maps to camera coordinates ``R_wc.T @ (X - C)``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from sunkit.errors import ValidationError
from sunkit.synth.mesh import rotation_about_axis
from sunkit.synth.profiles import Profile

__all__ = ["CameraPreset", "PRESETS", "MIXED_WEIGHTS", "ViewPose", "choose_preset", "sample_view", "look_at"]


@dataclass(frozen=True)
class CameraPreset:
    """Colour-aligned intrinsics of an RGB-D sensor and its stereo depth geometry.

    ``fx, fy, cx, cy`` (px) are those of the colour image the depth is aligned to.
    ``depth_fx_px`` and ``baseline_mm`` are those of the stereo depth module (noise model).
    """

    name: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_fx_px: float
    baseline_mm: float

    def to_dict(self) -> dict:
        """Plain dict of the preset."""
        return asdict(self)

    def scaled(self, factor: float) -> CameraPreset:
        """The preset for an image scaled by ``factor`` (e.g. 0.25 for fast tests)."""
        if factor == 1.0:
            return self
        w = max(8, int(round(self.width * factor)))
        h = max(8, int(round(self.height * factor)))
        fw, fh = w / self.width, h / self.height
        return CameraPreset(self.name, w, h, self.fx * fw, self.fy * fh, (self.cx + 0.5) * fw - 0.5,
                            (self.cy + 0.5) * fh - 0.5, self.depth_fx_px * fw, self.baseline_mm)


PRESETS: dict[str, CameraPreset] = {
    # RealSense D435: colour 640x480 (HFOV ~69 deg), depth module baseline 50 mm
    "d435": CameraPreset("d435", 640, 480, 615.0, 615.0, 319.5, 239.5, 390.0, 50.0),
    # RealSense D455: colour 848x480 (HFOV ~90 deg), baseline 95 mm
    "d455": CameraPreset("d455", 848, 480, 426.0, 426.0, 423.5, 239.5, 430.0, 95.0),
    # generic 1280x720 RGB-D (e.g. a D435 streaming 1280x720 colour; depth 1280x720)
    "hd": CameraPreset("hd", 1280, 720, 910.0, 910.0, 639.5, 359.5, 640.0, 50.0),
}
MIXED_WEIGHTS = {"d435": 0.5, "d455": 0.25, "hd": 0.25}


def choose_preset(rng: np.random.Generator, camera: str) -> CameraPreset:
    """Return the preset named ``camera`` (``"mixed"`` draws one by :data:`MIXED_WEIGHTS`),
    with small per-unit calibration jitter (focal +-1.5 %, principal point +-4 px)."""
    if camera == "mixed":
        names = list(MIXED_WEIGHTS)
        camera = names[int(rng.choice(len(names), p=list(MIXED_WEIGHTS.values())))]
    if camera not in PRESETS:
        raise ValidationError(f"camera: expected one of {sorted(PRESETS) + ['mixed']}, got {camera!r}")
    p = PRESETS[camera]
    f = p.fx * (1.0 + rng.uniform(-0.015, 0.015))
    return CameraPreset(p.name, p.width, p.height, round(f, 3), round(f * (1 + rng.normal(0, 5e-4)), 3),
                        round(p.cx + rng.uniform(-4, 4), 3), round(p.cy + rng.uniform(-4, 4), 3),
                        p.depth_fx_px, p.baseline_mm)


@dataclass(frozen=True)
class ViewPose:
    """A camera pose relative to the head (world mm).

    Attributes
    ----------
    view : str
        ``"front"`` or ``"side"``.
    R_wc : ndarray, shape (3, 3)
        Columns: camera x (right), y (down), z (forward) in world coordinates.
    C : ndarray, shape (3,)
        Camera centre, world mm.
    distance_mm : float
        Distance from the camera centre to the head centre.
    view_angle_deg : float
        Angle between the head axis and the direction from the head centre to the camera
        (0 = straight front, 90 = exactly side-on).
    """

    view: str
    R_wc: np.ndarray
    C: np.ndarray
    distance_mm: float
    view_angle_deg: float


def look_at(C: np.ndarray, target: np.ndarray, roll_rad: float = 0.0) -> np.ndarray:
    """Rotation ``R_wc`` (3, 3) of a camera at ``C`` looking at ``target`` with world z up."""
    z = np.asarray(target, float) - np.asarray(C, float)
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0])
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, np.array([0.0, 1.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z], 1)
    if roll_rad:
        R = rotation_about_axis(z, roll_rad) @ R
    return R


def _perpendicular(axis: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A unit vector perpendicular to axis, biased towards the horizontal (a hand-held camera)."""
    up = np.array([0.0, 0.0, 1.0])
    h = np.cross(axis, up)
    if np.linalg.norm(h) < 1e-6:
        h = np.cross(axis, np.array([1.0, 0.0, 0.0]))
    h /= np.linalg.norm(h)
    v = np.cross(axis, h)
    psi = rng.normal(0.0, np.radians(25.0)) + (np.pi if rng.uniform() < 0.5 else 0.0)
    return np.cos(psi) * h + np.sin(psi) * v


def sample_view(rng: np.random.Generator, view: str, axis: np.ndarray, preset: CameraPreset,
                profile: Profile, *, extent_mm: float, ground_z_mm: float) -> ViewPose:
    """Draw a camera pose for ``view`` around a head centred at the origin with unit ``axis``.

    Front views put the camera within ``profile.front_off_axis_deg`` of the head axis; side views
    put it perpendicular to the axis, turned ``profile.side_towards_front_deg`` towards the front.
    The distance is drawn from ``profile.distance_mm`` but at least far enough for a disc of
    ``extent_mm`` to fit in the image; the aim point is jittered while keeping it inside.
    """
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    for _attempt in range(50):
        if view == "front":
            off = np.radians(rng.uniform(*profile.front_off_axis_deg))
            u = rotation_about_axis(_perpendicular(axis, rng), off) @ axis
        else:
            perp = _perpendicular(axis, rng)
            beta = np.radians(rng.uniform(*profile.side_towards_front_deg))
            u = np.cos(beta) * perp + np.sin(beta) * axis
        u /= np.linalg.norm(u)
        d_fit = extent_mm / 2.0 + preset.fy * extent_mm * 1.1 / (0.88 * min(preset.height, preset.width))
        d_lo = max(profile.distance_mm[0], d_fit)
        d_hi = max(profile.distance_mm[1], d_lo + 1.0)
        dist = float(np.exp(rng.uniform(np.log(d_lo), np.log(d_hi))))
        C = u * dist
        if C[2] < ground_z_mm + 250.0:
            continue
        # aim jitter, shrinking until a sphere around the head (radius extent/2) projects inside the frame
        R0 = look_at(C, np.zeros(3))
        radius = extent_mm / 2.0
        ju, jv = rng.uniform(-1.0, 1.0, 2)
        roll = np.radians(rng.uniform(*profile.roll_deg))
        for shrink in (0.55, 0.35, 0.2, 0.1, 0.0):
            target = (R0[:, 0] * ju + R0[:, 1] * jv) * shrink * dist * 0.25
            R = look_at(C, target, roll)
            c = R.T @ (np.zeros(3) - C)
            r_px = preset.fx * radius / max(c[2] - radius, 1.0)
            px, py = preset.fx * c[0] / c[2] + preset.cx, preset.fy * c[1] / c[2] + preset.cy
            if r_px + 4 <= px <= preset.width - 1 - r_px - 4 and r_px + 4 <= py <= preset.height - 1 - r_px - 4:
                break
        angle = float(np.degrees(np.arccos(np.clip(u @ axis, -1.0, 1.0))))
        return ViewPose(view, R, C, dist, angle)
    raise ValidationError(f"sample_view: no {view} camera pose above the ground after 50 tries")
