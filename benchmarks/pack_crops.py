"""Pack a crop set small enough to travel with the working tree to a lent accelerator machine.

Usage::

    .venv/bin/python benchmarks/pack_crops.py SRC_DIR OUT_DIR [--max-mib 30] [--imgsz 320] [--quality 90]

``SRC_DIR`` is a ``sunkit synth-crops`` folder (``samples.csv``, ``crops/``). A GPU machine with
PyTorch but without open3d cannot render crops (``sunkit.synth`` ray-casts with it), and what is sent
to such a machine with the repository can be limited in size (``benchmarks/segmentation.md``, "The
accelerator run on a machine without open3d"). The pack holds the first rows of ``SRC_DIR``, in order, for as long
as they fit in ``--max-mib``: each crop's colour resized to at most ``--imgsz`` px on its long side
(the trainer's own letterbox size, so the model sees what it would have seen, up to the resampling)
and stored as JPEG of ``--quality``, its label polygons (normalised, unchanged) and intrinsics. The
depth images stay behind: an RGB model never reads them (a depth-channel recipe fails on the pack,
naming the missing file). ``OUT_DIR/samples.csv`` is a manifest of the same rows and columns, its
``color`` paths to the JPEGs; ``OUT_DIR/pack.json`` records the source, the settings, the rows kept
and the bytes.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import cv2
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def pack_crops(src: Path, out: Path, *, max_mib: float = 30.0, imgsz: int = 320, quality: int = 90) -> dict:
    """Write the pack (module docstring) and return what ``pack.json`` holds.

    Parameters
    ----------
    src, out : Path
        The crop set and the pack's folder (created; must not hold a pack already).
    max_mib : float
        Size budget of the pack's files, MiB (> 0).
    imgsz : int
        Longest side of a packed colour image, px (>= 32).
    quality : int
        JPEG quality, 1-100.

    Returns
    -------
    dict
        ``rows`` packed, ``rows_source``, ``bytes``, the settings and the source folder.

    Raises
    ------
    SystemExit
        A setting out of range, a missing source manifest, an existing pack, or not one row fits.
    """
    from sunkit.io import read_color, read_samples, write_samples

    if not max_mib > 0 or imgsz < 32 or not 1 <= quality <= 100:
        raise SystemExit(f"pack_crops: need max_mib > 0, imgsz >= 32 and quality 1-100, got {max_mib}, {imgsz}, {quality}")
    if not (src / "samples.csv").is_file():
        raise SystemExit(f"pack_crops: {src / 'samples.csv'} not found (a sunkit synth-crops folder holds one)")
    if (out / "samples.csv").exists():
        raise SystemExit(f"pack_crops: {out} already holds a pack; remove it first")
    df = read_samples(src / "samples.csv")
    files = out / "crops"
    files.mkdir(parents=True, exist_ok=True)
    budget, used, kept = int(max_mib * 2**20), 0, []
    for _, r in df.iterrows():
        stem = Path(r["color"]).name.removesuffix("_color.png").removesuffix(".png")
        img = read_color(r["color"])
        h, w = img.shape[:2]
        s = min(1.0, imgsz / max(h, w))
        if s < 1.0:
            img = cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
        ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:
            raise SystemExit(f"pack_crops: {r['color']}: JPEG encoding failed")
        labels = Path(r["labels"]).read_bytes() if r["labels"] else b""
        intr = Path(r["intrinsics"]).read_bytes()
        size = len(jpg) + len(labels) + len(intr) + 200  # the manifest row
        if used + size > budget:
            break
        (files / f"{stem}_color.jpg").write_bytes(jpg.tobytes())
        (files / f"{stem}_intrinsics.json").write_bytes(intr)
        row = r.copy()
        row["color"] = str(files / f"{stem}_color.jpg")
        row["intrinsics"] = str(files / f"{stem}_intrinsics.json")
        row["depth"] = str(files / f"{stem}_depth.png")  # not packed (module docstring)
        if r["labels"]:
            (files / f"{stem}_labels.txt").write_bytes(labels)
            row["labels"] = str(files / f"{stem}_labels.txt")
        kept.append(row)
        used += size
    if not kept:
        shutil.rmtree(out)
        raise SystemExit(f"pack_crops: not one crop of {src} fits in {max_mib} MiB")
    write_samples(pd.DataFrame(kept), out / "samples.csv")
    total = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    info = {"source": str(src), "rows": len(kept), "rows_source": len(df), "bytes": total, "max_mib": max_mib,
            "imgsz": imgsz, "quality": quality, "depth": "not packed"}
    (out / "pack.json").write_text(json.dumps(info, indent=2) + "\n")
    return info


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("src", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--max-mib", type=float, default=30.0)
    ap.add_argument("--imgsz", type=int, default=320)
    ap.add_argument("--quality", type=int, default=90)
    ns = ap.parse_args(argv)
    print(json.dumps(pack_crops(ns.src, ns.out, max_mib=ns.max_mib, imgsz=ns.imgsz, quality=ns.quality)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
