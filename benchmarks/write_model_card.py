"""Write ``sunkit/weights/MODEL_CARD.md`` from a weights file and an evaluation summary (no hand-typed numbers).

Usage::

    .venv/bin/python benchmarks/eval_segmentation.py data/benchmark --out runs/eval_segmentation
    .venv/bin/python benchmarks/write_model_card.py --weights sunkit/weights/mbla-yolo.pt \\
        --summary runs/eval_segmentation/summary.json [--out sunkit/weights/MODEL_CARD.md]
        [--ceiling runs/seg_resolution_ceiling/summary.json runs/seg_resolution_ceiling_zoom/summary.json]
        [--shifts runs/bm_shift_KIND/summary.json ...]   # eval_segmentation.py on appearance_shift.py copies

Every number in the card comes from the weights file's metadata (written by the trainer), from the
file itself (size, SHA-256) or from ``summary.json`` (written by ``eval_segmentation.py``), and the card
names the commands that produced them. The card names no local file: output folders under ``runs/``
are left out of the commands and the recipe (the recipe file in ``benchmarks/recipes/`` is named
instead), and a revision built from a working tree with uncommitted changes is written as its base
commit with that said in words.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(1 << 20):
            h.update(block)
    return h.hexdigest()


def _card_for(samples_csv: str | None) -> dict | None:
    """The dataset card whose samples_sha256 matches ``samples_csv`` (None when none does)."""
    if not samples_csv or not Path(samples_csv).is_file():
        return None
    digest = _sha256(Path(samples_csv))
    for card in sorted((ROOT / "data_manifests").glob("*.yaml")):
        raw = yaml.safe_load(card.read_text()) or {}
        if raw.get("samples_sha256") == digest:
            return {"name": raw.get("name", card.stem), "file": f"data_manifests/{card.name}",
                    "generator": raw.get("generator"), "samples_sha256": digest}
    return {"name": None, "file": None, "generator": None, "samples_sha256": digest}


def _rel(path) -> str:
    """A path relative to the repository when it lies inside it."""
    p = Path(str(path))
    return str(p.relative_to(ROOT)) if p.is_absolute() and p.is_relative_to(ROOT) else str(p)


_LOCAL_FIELDS = ("out", "init_weights")  # run folders and earlier exports: paths on the training machine


def _revision(rev) -> str:
    """A git revision in words: ``-dirty`` becomes "with uncommitted changes"."""
    rev = str(rev)
    if rev.endswith("-dirty"):
        return f"`{rev.removesuffix('-dirty')}` with uncommitted changes"
    return f"`{rev}`"


def _public_command(cmd: str) -> str:
    """A command line without its ``--out runs/...`` (an output folder on the machine that ran it)."""
    words, out, skip = cmd.split(), [], False
    for i, w in enumerate(words):
        if skip:
            skip = False
            continue
        if w == "--out" and i + 1 < len(words) and words[i + 1].startswith(("runs/", str(ROOT / "runs"))):
            skip = True
            continue
        out.append(w)
    return " ".join(out)


def _flat(d: dict) -> dict:
    """One level of nested mappings (such as a grouped ``augment``) merged into the top level."""
    out = {}
    for k, v in d.items():
        out.update(v if isinstance(v, dict) else {k: v})
    return out


def _recipe_for(cfg: dict) -> str | None:
    """The recipe file in ``benchmarks/recipes/`` whose every field ``cfg`` holds too (None when none does).

    Compared on the recipe file's own fields, paths of the training machine left out.
    """
    have = _flat({k: v for k, v in cfg.items() if not k.startswith("_")})
    for f in sorted((ROOT / "benchmarks" / "recipes").glob("*.yaml")):
        want = _flat(yaml.safe_load(f.read_text()) or {})
        if all(k in have and have[k] == v for k, v in want.items() if k not in _LOCAL_FIELDS):
            return f"benchmarks/recipes/{f.name}"
    return None


def _fmt(v, nd=4) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def _non_default(cfg: dict) -> dict:
    from sunkit.seg.train_config import TrainConfig

    defaults = _defaults(TrainConfig)
    fields = _flat({k: v for k, v in cfg.items() if not k.startswith("_")})
    return {k: v for k, v in fields.items() if k not in defaults or defaults[k] != v}


def _defaults(cls) -> dict:
    """Default of every field of a dataclass, the fields of a nested dataclass field (such as a grouped
    augmentation config) merged into the top level."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            value = f.default
        elif f.default_factory is not dataclasses.MISSING:
            value = f.default_factory()
        else:
            continue
        out.update(_defaults(type(value)) if dataclasses.is_dataclass(value) else {f.name: value})
    return out


def _ceiling_lines(ceilings: list[dict]) -> list[str]:
    """Table of ``seg_resolution_ceiling.py`` runs: measurement error of a perfect model per input size."""
    commands = [_public_command(c.get("command") or "python benchmarks/seg_resolution_ceiling.py data/benchmark "
                                "--imgsz 320 640 --limit 40") for c in ceilings]
    lines = ["### Resolution ceiling (a stand-in that outputs the ground truth through the YOLO-seg head)", "",
             "Commands: " + "; ".join(f"`{c}`" for c in commands) + " (`--limit 40`: the first 40 plants). "
             "Prototype logits = per-cell GT coverage on the 1/4 grid, then the real predictor (one pass, or "
             "two-pass zoom), `measure --masks labels` and evaluation vs truth:", "",
             "| masks | diameter MAPE % | thickness MAPE % | failed views | edge IoU, side views |",
             "|---|---|---|---|---|"]
    seen = set()
    for ceiling in ceilings:
        for k, r in ceiling.items():
            if not isinstance(r, dict) or k in seen:
                continue
            seen.add(k)
            t = r.get("vs_truth", {})
            iou = r.get("full_res_iou", {}).get("disc_edge_side", {}).get("mean_iou")
            name = ("ground-truth labels" if k == "oracle_labels" else
                    k.replace("gt_model_", "perfect model at ").replace("_zoom", " px, two-pass (zoom)")
                    + ("" if k.endswith("_zoom") else " px"))
            lines.append(f"| {name} | {_fmt(t.get('diameter_mape'), 2)} | {_fmt(t.get('thickness_mape'), 2)} | "
                         f"{r.get('views_failed')} of {r.get('views')} | {_fmt(iou, 3)} |")
    return lines + [""]


def build_card(weights: Path, summary: dict | None, ceiling: list[dict] | None = None,
               shifts: list[dict] | None = None) -> str:
    from sunkit.seg.weights import read_weights_meta

    meta = read_weights_meta(weights)
    cfg = dict(meta.get("train_config") or {})
    size_mb = weights.stat().st_size / 2**20
    train_card = _card_for(cfg.get("data"))
    lines = [
        "# Model card: MBLA-YOLO segmentation weights",
        "",
        "Generated by `benchmarks/write_model_card.py` from the weights file's metadata and the evaluation",
        "summary; do not edit numbers by hand.",
        "",
        "## Weights",
        f"- file: `{weights.relative_to(ROOT) if weights.is_relative_to(ROOT) else weights}` "
        f"({size_mb:.2f} MiB, float16, sha256 `{_sha256(weights)}`)",
        f"- variant: `{meta.get('variant')}` (scale `{meta.get('scale', 'n')}`), classes {meta.get('classes')} "
        f"= {meta.get('class_names')}",
        f"- training image size: {meta.get('imgsz')} px (default inference size)",
        f"- trained by sunkit {meta.get('sunkit_version')} at git revision {_revision(meta.get('git_revision'))}",
        "",
        "## Training",
        f"- data: `{cfg.get('data')}`"
        + (f", dataset card `{train_card['name']}` ({train_card['file']})" if train_card and train_card["name"] else
           " (no dataset card matched its samples.csv)" if train_card else ""),
        f"- epochs trained: {meta.get('epochs')}; wall time {_fmt((meta.get('wall_time_s') or 0) / 60, 1)} min; "
        f"device: {meta.get('device')}",
        "- recipe"
        + (f" `{recipe}`" if (recipe := _recipe_for(cfg)) else "")
        + " (TrainConfig fields that differ from the defaults; run folder and initial weights left out):",
        "",
        "```yaml",
        yaml.safe_dump({k: v for k, v in _non_default(cfg).items() if k not in _LOCAL_FIELDS},
                       sort_keys=True).rstrip(),
        "```",
        "",
        "Reproduce with `make weights` (the recipe files `benchmarks/recipes/mbla-yolo.N-*.train.yaml`, run in",
        "order), or `sunkit train --config CONFIG.yaml`, then export its last epoch with",
        "`sunkit.seg.weights.export_weights`, where CONFIG.yaml holds the fields above (the full resolved",
        "config is inside the weights file, `sunkit.seg.weights.read_weights_meta(path)['train_config']`).",
        "",
    ]
    init_sha = (cfg.get("_resolved") or {}).get("init_weights_sha256")
    if cfg.get("init_weights"):
        lines[-1:-1] = [
            "This run fine-tuned the export of the previous step of `make weights` as it was when it started"
            + (f" (sha256 `{init_sha}`)" if init_sha else "") + ".",
        ]
    members = meta.get("ensemble_members") or []
    if members:
        lines += [f"This file is an anchor-wise ensemble of {len(members)} models (`sunkit.seg.ensemble.EnsembleSeg`: "
                  "boxes and class scores averaged, and every anchor's mask logit the mean of the members'); it "
                  "costs one forward pass per member. The lines above and the validation metrics below describe member 1. The members:", "",
                  "| member | recipe | epochs | wall time min | seed | lr0 | git revision |",
                  "|---|---|---|---|---|---|---|"]
        for i, m in enumerate(members, 1):
            c = m.get("train_config") or {}
            recipe = _recipe_for(c)
            lines.append(f"| {i} | {'`' + recipe + '`' if recipe else 'n/a'} | {m.get('epochs')} | "
                         f"{_fmt((m.get('wall_time_s') or 0) / 60, 1)} | {c.get('seed')} | {c.get('lr0')} | "
                         f"{_revision(m.get('git_revision'))} |")
        lines.append("")
    vm = meta.get("metrics") or {}
    if vm:
        lines += ["Validation metrics of the exported epoch (trainer's `val` split, reference procedure):", "",
                  "| metric | value |", "|---|---|"]
        lines += [f"| {k} | {_fmt(v)} |" for k, v in vm.items() if k.startswith(("box_", "mask_"))]
        lines.append("")
    if summary:
        seg = summary.get("segmentation", {})
        bench = _card_for(str(Path(summary["data"]) / "samples.csv")) if summary.get("data") else None
        lines += [
            "## Evaluation",
            f"Data: `{_rel(summary.get('data'))}`"
            + (f" (dataset card `{bench['name']}`)" if bench and bench.get("name") else "")
            + f"; {int(seg.get('n_images', 0))} labelled captures; inference size {summary.get('imgsz')} px"
            + (f"; first {summary['limit']} plants only" if summary.get("limit") else "") + ".",
            "Command: `" + _public_command(summary.get("command") or f"python benchmarks/eval_segmentation.py "
                                           f"{_rel(summary.get('data'))} --weights {_rel(summary.get('weights'))}") + "`.",
            "",
            "### Segmentation (reference procedure: conf 0.001, IoU 0.7, masks at 1/4 of the letterboxed input)",
            "",
            "| class | box P | box R | box mAP50 | box mAP50-95 | mask P | mask R | mask mAP50 | mask mAP50-95 |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for name in ("disc_surface", "disc_edge"):
            if f"mask_map50_{name}" in seg:
                vals = [seg.get(f"{k}_{name}") for k in ("box_P", "box_R", "box_map50", "box_map", "mask_P",
                                                          "mask_R", "mask_map50", "mask_map")]
                lines.append(f"| {name} | " + " | ".join(_fmt(v, 3) for v in vals) + " |")
        vals = [seg.get(k) for k in ("box_P", "box_R", "box_map50", "box_map", "mask_P", "mask_R", "mask_map50",
                                     "mask_map")]
        lines += ["| all | " + " | ".join(_fmt(v, 3) for v in vals) + " |", ""]
        segp = summary.get("segmentation_predictor")
        if segp:
            lines += [f"### Segmentation by the deployed predictor (zoom {summary.get('zoom')}, zoom_conf "
                      f"{summary.get('zoom_conf')}, flip {summary.get('flip_tta')}, mask thresholds "
                      f"{summary.get('mask_threshold')}, edge refiner "
                      f"{'`' + Path(str(summary['refiner'])).name + '`' if summary.get('refiner') else 'none'}; conf 0.001, "
                      "IoU 0.7, max 30 detections; masks at the original image resolution); the mask targets are "
                      "read here", "",
                      "| class | box P | box R | box mAP50 | box mAP50-95 | mask P | mask R | mask mAP50 | mask mAP50-95 |",
                      "|---|---|---|---|---|---|---|---|---|"]
            for name in ("disc_surface", "disc_edge"):
                if f"mask_map50_{name}" in segp:
                    vals = [segp.get(f"{k}_{name}") for k in ("box_P", "box_R", "box_map50", "box_map", "mask_P",
                                                               "mask_R", "mask_map50", "mask_map")]
                    lines.append(f"| {name} | " + " | ".join(_fmt(v, 3) for v in vals) + " |")
            lines.append("")
        by_view = summary.get("segmentation_predictor_by_view") or {}
        if by_view:
            lines += ["The same, per view (a front view shows the rim only as slivers at the disc's margin):", "",
                      "| view | class | box mAP50 | mask P | mask R | mask mAP50 | mask mAP50-95 |",
                      "|---|---|---|---|---|---|---|"]
            for view, m in by_view.items():
                for name in ("disc_surface", "disc_edge"):
                    if f"mask_map50_{name}" in m:
                        vals = [m.get(f"{k}_{name}") for k in ("box_map50", "mask_P", "mask_R", "mask_map50", "mask_map")]
                        lines.append(f"| {view} | {name} | " + " | ".join(_fmt(v, 3) for v in vals) + " |")
            lines.append("")
        if summary.get("full_res_iou"):
            lines += [f"Mask IoU at the original image resolution (`sunkit segment`, conf {summary.get('conf')}, "
                      "written polygons vs GT labels):", "", "| class, view | mean IoU | min IoU | n |",
                      "|---|---|---|---|"]
            lines += [f"| {k} | {_fmt(v['mean_iou'], 3)} | {_fmt(v['min_iou'], 3)} | {v['n']} |"
                      for k, v in summary["full_res_iou"].items()]
            lines.append("")
        if "model" in summary:
            lines += ["### End to end (segment, then `measure --masks labels` on the predictions, then evaluate)", "",
                      "| masks | reference | diameter MAPE % | diameter MAE mm | thickness MAPE % | thickness MAE mm "
                      "| plants with diameter / thickness | failed views |", "|---|---|---|---|---|---|---|---|"]
            for tag in ("model", "oracle"):
                for ref in ("vs_truth", "vs_measurements"):
                    r = summary.get(tag, {}).get(ref)
                    if r:
                        lines.append(f"| {'model' if tag == 'model' else 'ground-truth labels'} | "
                                     f"{ref.removeprefix('vs_')} | {_fmt(r.get('diameter_mape'), 2)} | "
                                     f"{_fmt(r.get('diameter_mae'), 2)} | {_fmt(r.get('thickness_mape'), 2)} | "
                                     f"{_fmt(r.get('thickness_mae'), 2)} | {_fmt(r.get('diameter_n'), 0)} / {_fmt(r.get('thickness_n'), 0)} | "
                                     f"{summary[tag].get('views_failed')} of {summary[tag].get('views')} |")
            lines.append("")
        t = summary.get("targets") or {}
        if t:
            lines += ["### Accuracy targets", "", "| target | value | threshold | met |", "|---|---|---|---|"]
            for k, v in t.items():
                op = ">=" if k.startswith("mask") else "<="
                lines.append(f"| {k} | {_fmt(v['value'])} | {op} {v['target']} | {v['met']} |")
            lines.append("")
    if ceiling:
        lines += _ceiling_lines(ceiling)
    if shifts:
        lines += _shift_lines(summary, shifts)
    lines += ["## Limits", "- Trained and evaluated on procedurally generated scenes (sunkit.synth); real captures",
              "  from other cameras, lighting, backgrounds and petal shapes may score lower."]
    if shifts:
        lines += ["- Even simple changes of the colour images cost accuracy (\"Other looks\" above); a fine-tune",
                  "  with stronger colour, blur and noise augmentation made the masks and the diameter more robust",
                  "  but not the thickness, and is not shipped (`benchmarks/segmentation.md`, \"Other looks\")."]
    lines.append("")
    return "\n".join(lines)


def _shift_of(summary: dict) -> dict | None:
    """The ``shift.json`` that ``appearance_shift.py`` wrote beside the evaluated data (None if absent)."""
    f = Path(str(summary.get("data", ""))) / "shift.json"
    return json.loads(f.read_text()) if f.is_file() else None


def _shift_lines(summary: dict | None, shifts: list[dict]) -> list[str]:
    """Table of end-to-end runs on copies of the data with another look (``appearance_shift.py``)."""
    lines = ["### Other looks (the same scenes, only the colour images changed)", "",
             "Each row: `python benchmarks/appearance_shift.py DATA COPY --shift KIND --amount A`, then "
             "`eval_segmentation.py COPY --e2e-only --no-oracle`; vs truth, deployed settings.", "",
             "| colour images | diameter MAPE % | thickness MAPE % | plants with thickness | side edge IoU |",
             "|---|---|---|---|---|"]
    rows = ([("original", summary)] if summary and "model" in summary else [])
    for s in shifts:
        sh = _shift_of(s)
        rows.append((f"{sh['shift']} {sh['amount']:g}" if sh else _rel(s.get("data", "?")), s))
    for name, s in rows:
        t = s.get("model", {}).get("vs_truth", {})
        iou = (s.get("full_res_iou") or {}).get("disc_edge_side", {}).get("mean_iou")
        lines.append(f"| {name} | {_fmt(t.get('diameter_mape'), 2)} | {_fmt(t.get('thickness_mape'), 2)} | "
                     f"{_fmt(t.get('thickness_n'), 0)} | {_fmt(iou, 3)} |")
    return lines + [""]


def main(argv: list[str] | None = None) -> Path:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weights", default=str(ROOT / "sunkit" / "weights" / "mbla-yolo.pt"))
    p.add_argument("--summary", default=str(ROOT / "runs" / "eval_segmentation" / "summary.json"))
    p.add_argument("--out", default=str(ROOT / "sunkit" / "weights" / "MODEL_CARD.md"))
    p.add_argument("--ceiling", nargs="+", default=None, help="summary.json file(s) of benchmarks/seg_resolution_ceiling.py")
    p.add_argument("--shifts", nargs="+", default=None,
                   help="summary.json file(s) of eval_segmentation.py on appearance_shift.py copies")
    ns = p.parse_args(argv)
    summary_path = Path(ns.summary)
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else None
    ceiling = [json.loads(Path(c).read_text()) for c in ns.ceiling] if ns.ceiling else None
    shifts = [json.loads(Path(c).read_text()) for c in ns.shifts] if ns.shifts else None
    out = Path(ns.out)
    out.write_text(build_card(Path(ns.weights).resolve(), summary, ceiling, shifts))
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    main()
