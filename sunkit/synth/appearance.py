"""Appearance shifts: copies of a dataset whose colour images look different.

The segmentation model trained on one generator's rendering; a lab's camera, light and plants will
not look the same. :func:`write_shifted_copy` writes a copy of a dataset folder in which only the
RGB images change (depth, intrinsics, labels and ground truth stay the original files), with one of
these shifts, drawn per image from the seed:

- ``hue``: every pixel's hue turned by +-``amount`` degrees (sign drawn per image);
- ``white_balance``: the R and B gains multiplied by exp(+-``amount``) (a warmer or colder light);
- ``blur``: a Gaussian blur of sigma ``amount`` pixels (a defocus);
- ``noise``: Gaussian sensor noise of sigma ``amount`` grey levels (8-bit);
- ``jpeg``: JPEG compression at quality ``amount``;
- ``gamma``: gamma exp(+-``amount``) (another tone curve).

The copy is scored like the original (``benchmarks/eval_segmentation.py COPY``); the command lines
are in ``benchmarks/segmentation.md``.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np

from sunkit.io import read_color, read_samples, write_samples

__all__ = ["SHIFTS", "shift_image", "write_shifted_copy"]

SHIFTS = ("hue", "white_balance", "blur", "noise", "jpeg", "gamma")
"""The kinds of appearance shift, in the order of the module docstring."""


def shift_image(rgb: np.ndarray, shift: str, amount: float, rng: np.random.Generator) -> np.ndarray:
    """Apply one appearance shift to an RGB image.

    Parameters
    ----------
    rgb : (H, W, 3) uint8
        Colour image, RGB.
    shift : str
        One of :data:`SHIFTS` (module docstring).
    amount : float
        Its size: degrees (``hue``), log gain (``white_balance``), pixels (``blur``), grey levels
        (``noise``), JPEG quality 1-100 (``jpeg``) or log exponent (``gamma``).
    rng : numpy.random.Generator
        Draws the sign (hue, white balance, gamma) and the noise; one uniform draw per call, then
        the noise for ``noise``.

    Returns
    -------
    (H, W, 3) uint8
        The shifted image, RGB.

    Raises
    ------
    ValueError
        ``shift`` is not one of :data:`SHIFTS`.
    RuntimeError
        OpenCV could not encode the JPEG.
    """
    if shift not in SHIFTS:
        raise ValueError(f"shift: expected one of {SHIFTS}, got {shift!r}")
    sign = 1.0 if rng.uniform() < 0.5 else -1.0
    if shift == "hue":
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV_FULL)  # hue 0..255 for 0..360 degrees
        hsv[..., 0] = ((hsv[..., 0].astype(np.int32) + int(round(sign * amount * 256 / 360))) % 256).astype(np.uint8)
        return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB_FULL)
    f = rgb.astype(np.float32)
    if shift == "white_balance":
        f = f * np.array([np.exp(sign * amount), 1.0, np.exp(-sign * amount)], np.float32)
    elif shift == "blur":
        f = cv2.GaussianBlur(f, (0, 0), float(amount))
    elif shift == "noise":
        f = f + rng.normal(0.0, float(amount), f.shape).astype(np.float32)
    elif shift == "gamma":
        f = 255.0 * (f / 255.0) ** np.exp(sign * amount)
    elif shift == "jpeg":
        ok, buf = cv2.imencode(".jpg", rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(amount)])
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        return cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1].copy()
    return np.clip(np.round(f), 0, 255).astype(np.uint8)


def write_shifted_copy(
    data: str | Path, out: str | Path, *, shift: str, amount: float, seed: int = 0
) -> Path:
    """Write a copy of a dataset folder with every colour image shifted.

    Parameters
    ----------
    data : str or Path
        Dataset folder with ``samples.csv`` (``data_manifests/CONTRACT.md``); ``truth.csv`` and
        ``measurements.csv`` are copied when present.
    out : str or Path
        Folder to write into (created): ``captures/NNNNN_<name>`` colour PNGs, ``samples.csv``,
        the copied reference tables and ``shift.json``.
    shift : str, keyword-only
        One of :data:`SHIFTS`.
    amount : float, keyword-only
        Its size (:func:`shift_image`).
    seed : int, keyword-only
        Seed of the one generator that draws every image's shift, in manifest order.

    Returns
    -------
    Path
        ``out``. Its ``samples.csv`` points at the new colour images (absolute paths) and at the
        original depth, intrinsics and label files; ``shift.json`` names the shift, its amount, the
        seed and the source folder (``benchmarks/write_model_card.py --shifts`` reads it).
    """
    data, out = Path(data), Path(out)
    (out / "captures").mkdir(parents=True, exist_ok=True)
    df = read_samples(data / "samples.csv")
    rng = np.random.default_rng(seed)
    colors = []
    for i, r in enumerate(df.itertuples(index=False)):
        dst = out / "captures" / f"{i:05d}_{Path(r.color).name}"
        cv2.imwrite(str(dst), shift_image(read_color(r.color), shift, amount, rng)[..., ::-1])
        colors.append(str(dst.resolve()))
    df = df.copy()
    df["color"] = colors
    write_samples(df, out / "samples.csv")
    for name in ("truth.csv", "measurements.csv"):
        if (data / name).exists():
            shutil.copy(data / name, out / name)
    (out / "shift.json").write_text(json.dumps({"shift": shift, "amount": amount, "seed": seed,
                                                "source": str(data.resolve())}, indent=2) + "\n")
    return out
