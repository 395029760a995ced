"""ONNX export of the segmentation models and an onnxruntime parity check (the edge-device path).

The exported graph takes ``images`` ``[1, 3, imgsz, imgsz]`` float32 RGB in ``[0, 1]`` (``[1, 4, ...]``
with the depth channel of an RGB + depth model, :mod:`sunkit.seg.depth_channel`) and returns the
eval-mode outputs of :class:`~sunkit.seg.model.SegModel`: ``preds`` ``[1, 4 + nc + 32, A]`` (xywh pixels,
sigmoid scores, mask coefficients) and ``proto`` ``[1, 32, imgsz/4, imgsz/4]``.
"""

from __future__ import annotations

import copy
import inspect
import logging
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from sunkit.errors import DataFileError, ValidationError

__all__ = ["MIN_OPSET", "DecodedOutputs", "OnnxParity", "export_onnx", "check_onnx_parity"]

log = logging.getLogger(__name__)

#: Lowest accepted ONNX opset.
MIN_OPSET = 17


class DecodedOutputs(nn.Module):
    """Wrapper whose forward always returns the decoded (eval) outputs ``(preds, proto)``: the model's
    ``forward(images, raw=False)`` when it takes ``raw`` (a :class:`~sunkit.seg.model.SegModel`),
    else its plain forward (an ensemble decodes always)."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model
        self._raw_kw = "raw" in inspect.signature(model.forward).parameters

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.model(images, raw=False) if self._raw_kw else self.model(images)


def export_onnx(
    model: nn.Module,
    path: str | Path,
    *,
    imgsz: int = 640,
    opset: int = 18,
    fuse: bool = True,
) -> Path:
    """Export a segmentation model to ONNX with the torch.export-based exporter.

    Parameters
    ----------
    model : nn.Module
        A :class:`~sunkit.seg.model.SegModel`; it is copied, not modified.
    path : str or Path
        Output ``.onnx`` file (parent folders are created).
    imgsz : int
        Square input size in pixels, a multiple of 32 (the graph has a static shape).
    opset : int
        ONNX opset, at least :data:`MIN_OPSET` (18 is the exporter's native opset).
    fuse : bool
        Fold BatchNorm into the convs before exporting.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    ValidationError
        Bad ``imgsz`` or ``opset``.
    """
    if imgsz <= 0 or imgsz % 32:
        raise ValidationError(f"imgsz must be a positive multiple of 32, got {imgsz}")
    if opset < MIN_OPSET:
        raise ValidationError(f"opset must be >= {MIN_OPSET}, got {opset}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    m = copy.deepcopy(model).float().cpu().eval()
    if fuse and hasattr(m, "fuse"):
        m.fuse()
    wrapper = DecodedOutputs(m).eval()
    x = torch.zeros(1, int(getattr(m, "in_channels", 3)), imgsz, imgsz)  # 4 for an RGB + depth model
    with warnings.catch_warnings():
        # the exporter's own deprecation chatter (torch internals), not ours
        warnings.simplefilter("ignore", FutureWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", UserWarning)
        torch.onnx.export(
            wrapper,
            (x,),
            str(path),
            input_names=["images"],
            output_names=["preds", "proto"],
            opset_version=opset,
            dynamo=True,
            external_data=False,
            verbose=False,
        )
    log.info(
        "exported %s (opset %d, %dx%d) to %s", getattr(model, "variant", "model"), opset, imgsz, imgsz, path
    )
    return path


@dataclass(frozen=True)
class OnnxParity:
    """Agreement between the PyTorch model and its ONNX Runtime export on one random input.

    Attributes
    ----------
    imgsz : int
        Input size of the comparison (px).
    max_abs_diff_boxes_px : float
        Max absolute difference of the box rows (xywh, pixels).
    max_abs_diff_scores : float
        Max absolute difference of the class scores (in [0, 1]).
    max_abs_diff_coeffs : float
        Max absolute difference of the mask coefficients.
    max_abs_diff_proto : float
        Max absolute difference of the prototypes.
    atol : float
        Tolerance used for ``passed``.
    passed : bool
        Scores, coefficients and prototypes within ``atol``, and boxes within ``atol`` in normalised
        units (``max_abs_diff_boxes_px / imgsz``): box coordinates reach ``imgsz`` pixels, where one
        float32 ulp is already ``imgsz * 2**-24`` (6e-5 px at 640), so an absolute pixel tolerance of
        1e-4 would test rounding, not the export.
    """

    imgsz: int
    max_abs_diff_boxes_px: float
    max_abs_diff_scores: float
    max_abs_diff_coeffs: float
    max_abs_diff_proto: float
    atol: float
    passed: bool

    def to_dict(self) -> dict:
        """Plain dict for one table row."""
        return asdict(self)


def check_onnx_parity(
    model: nn.Module,
    onnx_path: str | Path,
    *,
    seed: int = 0,
    atol: float = 1e-4,
    threads: int = 2,
) -> OnnxParity:
    """Compare the eval-mode PyTorch outputs with ONNX Runtime on a uniform random image.

    Parameters
    ----------
    model : nn.Module
        The model that was exported (fused or not: folding BN changes outputs by float rounding only).
    onnx_path : str or Path
        File written by :func:`export_onnx`.
    seed : int
        Seed of the random input.
    atol : float
        Tolerance for ``passed``.
    threads : int
        ONNX Runtime intra-op threads.

    Returns
    -------
    OnnxParity
    """
    import onnxruntime as ort

    onnx_path = Path(onnx_path)
    if not onnx_path.is_file():
        raise DataFileError(f"ONNX file not found: {onnx_path}")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(onnx_path), opts, providers=["CPUExecutionProvider"])
    shape = [d if isinstance(d, int) else 1 for d in sess.get_inputs()[0].shape]
    rng = np.random.default_rng(seed)
    x = rng.random(shape, dtype=np.float32)
    preds_ort, proto_ort = sess.run(["preds", "proto"], {"images": x})
    m = copy.deepcopy(model).float().cpu().eval()
    with torch.inference_mode():
        preds, proto = m(torch.from_numpy(x), raw=False)
    diff = np.abs(preds.numpy() - preds_ort)  # [1, 4 + nc + nm, A]
    nm = int(getattr(m, "num_masks", 32))
    nc = diff.shape[1] - 4 - nm
    imgsz = int(shape[-1])
    d_boxes = float(diff[:, :4].max())
    d_scores = float(diff[:, 4 : 4 + nc].max())
    d_coeffs = float(diff[:, 4 + nc :].max())
    d_proto = float(np.abs(proto.numpy() - proto_ort).max())
    passed = d_boxes / imgsz <= atol and max(d_scores, d_coeffs, d_proto) <= atol
    return OnnxParity(imgsz, d_boxes, d_scores, d_coeffs, d_proto, atol, bool(passed))
