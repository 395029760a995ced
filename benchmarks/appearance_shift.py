"""A copy of a dataset whose colour images look different: how much does the model's accuracy depend on one look?

The segmentation model trained on one generator's rendering. A lab's camera, light and plants will
not look the same, so this writes a copy of a dataset folder in which only the RGB images change
(depth, intrinsics, labels and ground truth are the original files), with one of these shifts,
drawn per image from the seed:

- ``hue``: every pixel's hue turned by +-``amount`` degrees (sign drawn per image);
- ``white_balance``: the R and B gains multiplied by exp(+-``amount``) (a warmer or colder light);
- ``blur``: a Gaussian blur of ``amount`` pixels (sigma; a defocus);
- ``noise``: Gaussian sensor noise of ``amount`` grey levels (sigma, 8-bit);
- ``jpeg``: JPEG compression at quality ``amount``;
- ``gamma``: gamma exp(+-``amount``) (another tone curve).

Then score it exactly like the original, e.g. (the tuning set; never the benchmark card for a choice)::

    .venv/bin/python benchmarks/appearance_shift.py runs/tuneall runs/shift_hue20 --shift hue --amount 20
    .venv/bin/python benchmarks/eval_segmentation.py runs/shift_hue20 --out runs/tune_hue20 --e2e-only --no-oracle

The copy's ``samples.csv`` points at the new colour images and at the original depth, intrinsics and
label files; ``truth.csv`` and ``measurements.csv`` are copied; ``shift.json`` names the shift, its
amount, the seed and the source folder (``benchmarks/write_model_card.py --shifts`` reads it).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sunkit.io import read_color, read_samples, write_samples  # noqa: E402

SHIFTS = ("hue", "white_balance", "blur", "noise", "jpeg", "gamma")


def shift_image(rgb: np.ndarray, shift: str, amount: float, rng: np.random.Generator) -> np.ndarray:
    """One appearance shift of an RGB image.

    Parameters
    ----------
    rgb : (H, W, 3) uint8
    shift : str
        One of :data:`SHIFTS` (module docstring).
    amount : float
        Its size, in the unit the module docstring gives.
    rng : numpy Generator
        Draws the sign (hue, white balance, gamma) and the noise.

    Returns
    -------
    (H, W, 3) uint8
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


def main(argv: list[str] | None = None) -> Path:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data", help="dataset folder with samples.csv and truth.csv")
    p.add_argument("out", help="folder to write the shifted copy into")
    p.add_argument("--shift", choices=SHIFTS, required=True)
    p.add_argument("--amount", type=float, required=True)
    p.add_argument("--seed", type=int, default=0)
    ns = p.parse_args(argv)
    data, out = Path(ns.data), Path(ns.out)
    (out / "captures").mkdir(parents=True, exist_ok=True)
    df = read_samples(data / "samples.csv")
    rng = np.random.default_rng(ns.seed)
    colors = []
    for i, r in enumerate(df.itertuples(index=False)):
        dst = out / "captures" / f"{i:05d}_{Path(r.color).name}"
        cv2.imwrite(str(dst), shift_image(read_color(r.color), ns.shift, ns.amount, rng)[..., ::-1])
        colors.append(str(dst.resolve()))
    df = df.copy()
    df["color"] = colors
    write_samples(df, out / "samples.csv")
    for name in ("truth.csv", "measurements.csv"):
        if (data / name).exists():
            shutil.copy(data / name, out / name)
    (out / "shift.json").write_text(json.dumps({"shift": ns.shift, "amount": ns.amount, "seed": ns.seed,
                                                "source": str(data.resolve())}, indent=2) + "\n")
    print(f"{len(df)} colour images ({ns.shift} {ns.amount:g}) -> {out}")
    return out


if __name__ == "__main__":
    main()
