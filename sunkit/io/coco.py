"""COCO instance segmentation in and out: ``sunkit import coco`` and its inverse, :func:`labels_to_coco`.

A COCO file (``images``, ``annotations``, ``categories``) is what annotation tools such as CVAT,
Label Studio or Roboflow export. :func:`import_coco` turns it into sunkit's YOLO-seg label files
(:mod:`sunkit.io.labels`) for the rows of a ``samples.csv``, matched by the colour image's file name,
and writes a new manifest whose ``labels`` column points at them.

Conventions:

- COCO coordinates are continuous pixel coordinates, pixel ``i`` spanning ``[i, i + 1)``, the same
  as sunkit's, so a polygon vertex ``(x, y)`` becomes ``(x / width, y / height)``.
- A segmentation is a list of polygons (``[[x1, y1, x2, y2, ...], ...]``) or a run-length encoding
  (``{"size": [H, W], "counts": ...}``, compressed string or uncompressed list; decoded with
  pycocotools). An RLE mask is traced into polygons with :func:`~sunkit.io.labels.polygons_from_mask`
  at a quarter-pixel resolution; a mask that its polygons reproduce with an IoU below
  :data:`MIN_TRACE_IOU` (holes, which YOLO polygons cannot hold) is reported.
- All annotations of one class on one image are the fragments of one instance (the data contract's
  rule): their polygons become lines of that class.
- Category names map to sunkit classes through ``classes`` (``--classes disc_surface=NAME,
  disc_edge=NAME``); by default the categories named ``disc_surface`` and ``disc_edge``.
"""

from __future__ import annotations

import json
import os
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import numpy as np
import pandas as pd

from sunkit.errors import DataFileError, LabelError
from sunkit.io.labels import (
    CLASS_NAMES,
    LabelInstance,
    polygons_from_mask,
    rasterize_labels,
    rasterize_polygons,
    read_labels,
    write_labels,
)
from sunkit.io.manifest import PATH_COLUMNS, read_samples

__all__ = ["MIN_TRACE_IOU", "CocoImport", "import_coco", "labels_to_coco", "parse_classes", "read_coco"]

MIN_TRACE_IOU = 0.99
"""An RLE mask whose traced polygons reproduce it with a lower IoU is reported."""

_ENCODINGS = ("polygon", "rle")


def parse_classes(text: str | None) -> dict[str, int]:
    """COCO category name -> sunkit class index, from ``"disc_surface=NAME,disc_edge=NAME"``.

    Parameters
    ----------
    text : str or None
        Comma-separated ``sunkit_class=coco_name`` pairs; a class may be named more than once (several
        COCO categories become one class). A class left out keeps its own name; None or ``""`` gives
        the default, each class's own name (``disc_surface``, ``disc_edge``).

    Returns
    -------
    dict
        ``{coco_category_name: class_index}``.

    Raises
    ------
    LabelError
        A pair without ``=``, an unknown sunkit class, or a blank name.
    """
    named: dict[int, list[str]] = defaultdict(list)
    for pair in filter(None, (p.strip() for p in (text or "").split(","))):
        key, sep, name = (s.strip() for s in pair.partition("="))
        if not sep or not name:
            raise LabelError(f"--classes: expected sunkit_class=COCO_NAME, got {pair!r}")
        if key not in CLASS_NAMES:
            raise LabelError(f"--classes: unknown sunkit class {key!r}; expected {', '.join(CLASS_NAMES)}")
        named[CLASS_NAMES.index(key)].append(name)
    out: dict[str, int] = {}
    for cls, own in enumerate(CLASS_NAMES):
        for name in named.get(cls, [own]):
            if name in out and out[name] != cls:
                raise LabelError(f"--classes: COCO category {name!r} is mapped to two classes")
            out[name] = cls
    return out


def _fail(path: Path, where: str, what: str) -> LabelError:
    return LabelError(f"{path}, {where}: {what}")


def read_coco(path: str | Path) -> dict:
    """Read and check a COCO instance-segmentation JSON.

    Parameters
    ----------
    path : str or Path
        The file: ``images`` (``id, file_name, width, height``), ``annotations`` (``id, image_id,
        category_id``, ``segmentation``) and ``categories`` (``id, name``).

    Returns
    -------
    dict
        The parsed JSON, unchanged.

    Raises
    ------
    DataFileError
        The file is missing or is not JSON.
    LabelError
        A section or a field is missing or malformed, or an annotation names an image or a category
        the file does not define; the message names the entry (``annotations[12]``).
    """
    path = Path(path)
    try:
        coco = json.loads(path.read_text())
    except FileNotFoundError:
        raise DataFileError(f"{path}: COCO annotation file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DataFileError(f"{path}: not a readable COCO JSON ({e})") from None
    if not isinstance(coco, dict):
        raise LabelError(f"{path}: expected a COCO JSON object, got {type(coco).__name__}")
    for section in ("images", "annotations", "categories"):
        if not isinstance(coco.get(section), list):
            raise LabelError(f"{path}: missing list {section!r} (a COCO instance-segmentation file has "
                             "images, annotations and categories)")
    sizes = {}
    for i, im in enumerate(coco["images"]):
        if not isinstance(im, dict) or any(k not in im for k in ("id", "file_name", "width", "height")):
            raise _fail(path, f"images[{i}]", "needs id, file_name, width and height")
        w, h = im["width"], im["height"]
        if not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in (w, h)):
            raise _fail(path, f"images[{i}]", f"width and height must be positive integers, got {w!r} x {h!r}")
        if im["id"] in sizes:
            raise _fail(path, f"images[{i}]", f"duplicate image id {im['id']!r}")
        sizes[im["id"]] = (h, w)
    cats = set()
    for i, c in enumerate(coco["categories"]):
        if not isinstance(c, dict) or "id" not in c or not isinstance(c.get("name"), str):
            raise _fail(path, f"categories[{i}]", "needs an id and a name")
        cats.add(c["id"])
    for i, a in enumerate(coco["annotations"]):
        if not isinstance(a, dict) or "image_id" not in a or "category_id" not in a:
            raise _fail(path, f"annotations[{i}]", "needs image_id and category_id")
        if a["image_id"] not in sizes:
            raise _fail(path, f"annotations[{i}]", f"image_id {a['image_id']!r} is not in images")
        if a["category_id"] not in cats:
            raise _fail(path, f"annotations[{i}]", f"category_id {a['category_id']!r} is not in categories")
    return coco


def _rle_mask(seg: dict, height: int, width: int, where: str) -> np.ndarray:
    from pycocotools import mask as mask_utils

    size, counts = seg.get("size"), seg.get("counts")
    if list(size or []) != [height, width]:
        raise LabelError(f"{where}: RLE size {size!r} differs from the image's [height, width] [{height}, {width}]")
    if isinstance(counts, list):
        rle = mask_utils.frPyObjects({"size": [height, width], "counts": counts}, height, width)
    elif isinstance(counts, (str, bytes)):
        rle = {"size": [height, width], "counts": counts.encode("ascii") if isinstance(counts, str) else counts}
    else:
        raise LabelError(f"{where}: RLE counts must be a string or a list of integers")
    try:
        return mask_utils.decode(rle).astype(bool)
    except (ValueError, TypeError) as e:
        raise LabelError(f"{where}: undecodable RLE ({e})") from None


def _instances(seg, cls: int, height: int, width: int, where: str, notes: list[str]) -> list[LabelInstance]:
    """LabelInstances of one annotation's segmentation (image ``height`` x ``width`` px)."""
    scale = np.array([width, height], dtype=np.float64)
    if isinstance(seg, dict):
        mask = _rle_mask(seg, height, width, where)
        polys = polygons_from_mask(mask, min_area_px=0.1, upsample=4, tolerance_px=0.1)
        traced = rasterize_polygons([p * scale for p in polys], height, width)
        union = int((traced | mask).sum())
        iou = 1.0 if union == 0 else int((traced & mask).sum()) / union
        if iou < MIN_TRACE_IOU:
            notes.append(f"{where}: its polygons reproduce the RLE mask with IoU {iou:.3f} only "
                         "(holes or hair-thin parts, which YOLO polygons cannot hold)")
        return [LabelInstance(cls, p) for p in polys]
    if not isinstance(seg, list):
        raise LabelError(f"{where}: segmentation must be a list of polygons or an RLE object")
    out = []
    for k, flat in enumerate(seg):
        values = np.asarray(flat, dtype=np.float64) if isinstance(flat, list) else np.array([])
        if values.ndim != 1 or len(values) < 6 or len(values) % 2 or not np.all(np.isfinite(values)):
            notes.append(f"{where}: polygon {k} is not x1 y1 x2 y2 x3 y3 ... (at least 3 points); skipped")
            continue
        px = values.reshape(-1, 2)
        if np.any(px < -1.0) or np.any(px > scale + 1.0):
            notes.append(f"{where}: polygon {k} reaches more than a pixel outside the image; clipped")
        out.append(LabelInstance(cls, np.clip(px / scale, 0.0, 1.0)))
    return out


def _image_size(path: str) -> tuple[int, int] | None:
    """(height, width) of an image from its header, or None when it cannot be read."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return im.height, im.width
    except (OSError, UnidentifiedImageError):
        return None


def labels_to_coco(samples: str | Path | pd.DataFrame, *, encoding: str = "polygon") -> dict:
    """The labels of a manifest as a COCO instance-segmentation object (the inverse of :func:`import_coco`).

    Parameters
    ----------
    samples : str, Path or DataFrame
        A ``samples.csv`` or the frame :func:`~sunkit.io.read_samples` returns (absolute paths).
        Rows with a blank ``labels`` cell are left out.
    encoding : {"polygon", "rle"}, keyword-only
        ``polygon`` writes each class's fragments as the polygons of one annotation (pixel
        coordinates); ``rle`` rasterises them (:func:`~sunkit.io.rasterize_labels`) and writes a
        compressed run-length encoding.

    Returns
    -------
    dict
        ``images`` (id = manifest row; ``file_name`` = the colour path relative to the manifest's
        folder when the manifest is a file, else its base name; width and height in px),
        ``annotations`` (one per image and class present: ``segmentation``, ``area`` in px,
        ``bbox`` ``[x, y, w, h]`` in px, ``iscrowd`` 0) and ``categories`` (id 1 ``disc_surface``,
        2 ``disc_edge``). Write it with ``json.dump``.

    Raises
    ------
    LabelError
        An unknown ``encoding``, or a label file that is malformed.
    DataFileError
        A colour image or label file that is missing or unreadable.
    """
    from pycocotools import mask as mask_utils

    if encoding not in _ENCODINGS:
        raise LabelError(f"encoding must be one of {', '.join(_ENCODINGS)}, got {encoding!r}")
    base = None
    if not isinstance(samples, pd.DataFrame):
        base = Path(samples).resolve().parent
        samples = read_samples(samples)
    images, annotations = [], []
    for r in samples.itertuples(index=False):
        if not r.labels:
            continue
        size = _image_size(r.color)
        if size is None:
            raise DataFileError(f"{r.color}: colour image not found or unreadable")
        h, w = size
        name = Path(r.color).name if base is None else Path(os.path.relpath(r.color, base)).as_posix()
        images.append({"id": int(r.row), "file_name": name, "width": w, "height": h})
        instances = read_labels(r.labels, num_classes=len(CLASS_NAMES))
        masks = rasterize_labels(instances, h, w, num_classes=len(CLASS_NAMES))
        for cls in sorted({int(i.cls) for i in instances}):
            rle = mask_utils.encode(np.asfortranarray(masks[cls].astype(np.uint8)))
            if encoding == "rle":
                seg = {"size": [h, w], "counts": rle["counts"].decode("ascii")}
            else:
                seg = [[float(v) for v in i.pixels(h, w).ravel()] for i in instances if i.cls == cls]
            annotations.append({
                "id": len(annotations) + 1, "image_id": int(r.row), "category_id": cls + 1,
                "segmentation": seg, "area": float(mask_utils.area(rle)),
                "bbox": [float(v) for v in mask_utils.toBbox(rle)], "iscrowd": 0,
            })
    categories = [{"id": k + 1, "name": n, "supercategory": "sunflower"} for k, n in enumerate(CLASS_NAMES)]
    return {"info": {"description": "sunkit labels"}, "images": images, "annotations": annotations,
            "categories": categories}


@dataclass(frozen=True)
class CocoImport:
    """What :func:`import_coco` did.

    Parameters
    ----------
    samples_csv : Path
        The manifest written (``OUT/samples.csv``).
    matched : int
        Manifest rows that got a label file (one per matched COCO image).
    unmatched_images : tuple of str
        One line per COCO image left out, with the reason (no row has that file name, two rows do,
        the sizes differ, ...).
    unlabelled_rows : tuple of str
        One line per manifest row that no COCO image matched (its ``labels`` cell is blank).
    skipped_categories : tuple of str
        One line per COCO category that maps to no sunkit class (its annotations are not imported),
        and per ``classes`` name that no category has.
    notes : tuple of str
        Annotations skipped or changed (malformed polygons, clipped vertices, RLE masks with holes).
    """

    samples_csv: Path
    matched: int
    unmatched_images: tuple[str, ...]
    unlabelled_rows: tuple[str, ...]
    skipped_categories: tuple[str, ...]
    notes: tuple[str, ...]


def _match_images(images: list[dict], rows: pd.DataFrame) -> tuple[dict[int, int], list[str]]:
    """COCO image index -> manifest position, by colour file name; the reasons of the rest."""
    by_name: dict[str, list[int]] = defaultdict(list)
    for pos, color in enumerate(rows["color"]):
        by_name[Path(color).name].append(pos)
    matched, unmatched, taken = {}, [], {}
    for i, im in enumerate(images):
        parts = PurePosixPath(str(im["file_name"]).replace("\\", "/")).parts
        candidates = by_name.get(parts[-1] if parts else "", [])
        # several rows share the base name: keep those whose path ends with more of file_name
        for k in range(2, len(parts) + 1):
            if len(candidates) <= 1:
                break
            tail = parts[-k:]
            narrower = [p for p in candidates if Path(rows["color"].iloc[p]).parts[-k:] == tail]
            candidates = narrower or candidates
            if not narrower:
                break
        if not candidates:
            unmatched.append(f"{im['file_name']}: no manifest row has a colour image of that name")
        elif len(candidates) > 1:
            which = ", ".join(str(int(rows["row"].iloc[p])) for p in candidates)
            unmatched.append(f"{im['file_name']}: ambiguous, rows {which} have a colour image of that name")
        elif candidates[0] in taken:
            unmatched.append(f"{im['file_name']}: row {int(rows['row'].iloc[candidates[0]])} is already "
                             f"matched by {images[taken[candidates[0]]]['file_name']}")
        else:
            taken[candidates[0]] = i
            matched[i] = candidates[0]
    return matched, unmatched


def _portable(path: str, base: Path) -> str:
    """``path`` relative to ``base`` (POSIX separators), absolute where no relative path exists."""
    if not path:
        return ""
    try:
        return Path(os.path.relpath(Path(path).resolve(), base)).as_posix()
    except ValueError:  # another drive (Windows)
        return Path(path).resolve().as_posix()


def import_coco(annotations_json: str | Path, samples_csv: str | Path, out_dir: str | Path, *,
                classes: dict[str, int] | None = None) -> CocoImport:
    """Write the COCO annotations of a manifest's captures as YOLO-seg files and a new ``samples.csv``.

    Parameters
    ----------
    annotations_json : str or Path
        COCO instance segmentation (:func:`read_coco`); polygons and RLE are both read.
    samples_csv : str or Path
        The manifest whose rows the images are matched to, by the base name of the ``color`` path
        (and as many parent folders of ``file_name`` as it takes when several rows share a name).
    out_dir : str or Path
        Output folder (created): one ``<colour stem>.txt`` per matched image (``<stem>_row<N>.txt``
        where stems repeat) and ``samples.csv``, the input rows in order with ``labels`` pointing at
        them (blank for a row no image matched) and every path relative to ``out_dir``.
    classes : dict, optional, keyword-only
        COCO category name -> class index (:func:`parse_classes`); default each class's own name.

    Returns
    -------
    CocoImport
        Counts and the lines saying what was left out.

    Raises
    ------
    LabelError
        The COCO file is malformed, no category maps to a sunkit class, no image matches a row, or
        ``out_dir/samples.csv`` is the input manifest itself.
    DataFileError, ManifestError
        A missing or unreadable input file.
    """
    ann_path, out = Path(annotations_json), Path(out_dir)
    coco = read_coco(ann_path)
    classes = parse_classes(None) if classes is None else dict(classes)
    rows = read_samples(samples_csv, strict=False)
    if (out / "samples.csv").resolve() == Path(samples_csv).resolve():
        raise LabelError(f"{samples_csv}: --out {out} would overwrite this manifest; choose another folder")

    cat_class = {c["id"]: classes[c["name"]] for c in coco["categories"] if c["name"] in classes}
    if not cat_class:
        names = ", ".join(repr(c["name"]) for c in coco["categories"]) or "none"
        raise LabelError(f"{ann_path}: no category maps to a sunkit class (categories: {names}); map them with "
                         "--classes disc_surface=NAME,disc_edge=NAME")
    per_cat = Counter(a["category_id"] for a in coco["annotations"])
    skipped = [f"category {c['name']!r} (id {c['id']}): {per_cat[c['id']]} annotation(s) not imported "
               "(it maps to no sunkit class)" for c in coco["categories"] if c["id"] not in cat_class]
    present = {c["name"] for c in coco["categories"]}
    skipped += [f"no COCO category is named {name!r} (meant for {CLASS_NAMES[cls]})"
                for name, cls in classes.items() if name not in present]

    matched, unmatched = _match_images(coco["images"], rows)
    by_image = defaultdict(list)
    for k, a in enumerate(coco["annotations"]):
        by_image[a["image_id"]].append((k, a))
    stems = Counter(Path(c).stem for c in rows["color"])
    out.mkdir(parents=True, exist_ok=True)
    labels = [""] * len(rows)
    rejected = set()
    notes: list[str] = [f"row {int(r.row)}: {r.row_error} (carried unchanged)"
                        for r in rows.itertuples(index=False) if r.row_error]
    for i, pos in matched.items():
        im, color = coco["images"][i], rows["color"].iloc[pos]
        size = _image_size(color)
        if size != (im["height"], im["width"]):
            found = "missing or unreadable" if size is None else f"{size[1]}x{size[0]}"
            unmatched.append(f"{im['file_name']}: the COCO file says {im['width']}x{im['height']} but {color} "
                             f"is {found}")
            rejected.add(pos)
            continue
        instances: list[LabelInstance] = []
        for k, a in by_image[im["id"]]:
            if a["category_id"] not in cat_class:
                continue
            where = f"{ann_path}, annotations[{k}] (image {im['file_name']})"
            if "segmentation" not in a:
                notes.append(f"{where}: no segmentation (a box only); skipped")
                continue
            instances += _instances(a["segmentation"], cat_class[a["category_id"]], im["height"], im["width"],
                                    where, notes)
        stem = Path(color).stem
        name = f"{stem}.txt" if stems[stem] == 1 else f"{stem}_row{int(rows['row'].iloc[pos])}.txt"
        write_labels(out / name, sorted(instances, key=lambda inst: inst.cls))
        labels[pos] = str(out / name)
    n_matched = sum(bool(s) for s in labels)
    if n_matched == 0:
        first = unmatched[0] if unmatched else "the file has no images"
        raise LabelError(f"{ann_path}: none of its {len(coco['images'])} image(s) matched a row of {samples_csv} "
                         f"by colour file name (first: {first})")

    table = rows.drop(columns=["row", "row_error"])
    table["labels"] = labels
    base = out.resolve()
    for c in PATH_COLUMNS:
        table[c] = [_portable(p, base) for p in table[c]]
    table.to_csv(out / "samples.csv", index=False, lineterminator="\n")
    unlabelled = [f"row {int(rows['row'].iloc[p])} ({Path(rows['color'].iloc[p]).name}): no image in "
                  f"{ann_path.name}; labels left blank" for p in range(len(rows)) if not labels[p] and p not in rejected]
    return CocoImport(out / "samples.csv", n_matched, tuple(unmatched), tuple(unlabelled), tuple(skipped),
                      tuple(notes))
