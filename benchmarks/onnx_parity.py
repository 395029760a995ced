"""ONNX export parity of the four variants: PyTorch eval outputs vs ONNX Runtime on a random image.

Usage::

    .venv/bin/python benchmarks/onnx_parity.py --imgsz 640

BatchNorm running statistics are randomised first (a fresh model has mean 0 / var 1, which would make
folding trivial), the model is exported BN-folded, and the unfused PyTorch model is the reference.
"""

from __future__ import annotations

import argparse
import logging
import tempfile
from pathlib import Path

VARIANTS = ("yolo11n-seg", "yolo11n-seg-ckmb", "yolo11n-seg-ladh", "mbla-yolo")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--imgsz", type=int, default=640)
    p.add_argument("--classes", type=int, default=2)
    p.add_argument("--opset", type=int, default=18)
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args()
    import onnx
    import torch

    from sunkit.seg.export import check_onnx_parity, export_onnx
    from sunkit.seg.model import build_model

    logging.getLogger("torch.onnx").setLevel(logging.ERROR)
    torch.set_num_threads(args.threads)
    print(f"imgsz={args.imgsz} classes={args.classes} requested opset={args.opset} torch={torch.__version__}")
    header = (
        f"{'variant':<18} {'opset':>5} {'boxes px':>10} {'scores':>10} {'coeffs':>10} {'proto':>10} passed"
    )
    print(header)
    with tempfile.TemporaryDirectory() as tmp:
        for variant in VARIANTS:
            torch.manual_seed(0)
            model = build_model(variant, num_classes=args.classes)
            with torch.no_grad():
                for mod in model.modules():
                    if isinstance(mod, torch.nn.BatchNorm2d):
                        mod.running_mean.uniform_(-0.2, 0.2)
                        mod.running_var.uniform_(0.5, 2.0)
            path = export_onnx(model, Path(tmp) / f"{variant}.onnx", imgsz=args.imgsz, opset=args.opset)
            opset = max(o.version for o in onnx.load(str(path)).opset_import if o.domain in ("", "ai.onnx"))
            r = check_onnx_parity(model, path, threads=args.threads)
            print(
                f"{variant:<18} {opset:>5} {r.max_abs_diff_boxes_px:>10.2e} {r.max_abs_diff_scores:>10.2e} "
                f"{r.max_abs_diff_coeffs:>10.2e} {r.max_abs_diff_proto:>10.2e} {r.passed}"
            )


if __name__ == "__main__":
    main()
