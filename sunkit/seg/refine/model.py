"""The edge refiner network (:class:`EdgeRefiner`), its input (:func:`refiner_input`) and its file.

See :mod:`sunkit.seg.refine` for what it does and how it is trained.
"""

from __future__ import annotations

import logging
import math
import os
import pickle
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sunkit.errors import ModelError, ValidationError
from sunkit.seg.result import SegResult

__all__ = [
    "EDGE",
    "SURFACE",
    "EdgeRefiner",
    "load_refiner",
    "refiner_input",
    "resize_map",
    "save_refiner",
]

logger = logging.getLogger(__name__)

SURFACE, EDGE = 0, 1
#: The model's edge probability is clipped to [_PRIOR_EPS, 1 - _PRIOR_EPS] before its logit is the
#: refiner's starting point (+-3.9), so that a correction of a few logits can overturn it.
_PRIOR_EPS = 0.02


def _block(c_in: int, c_out: int, *, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride, padding=dilation, dilation=dilation, bias=False),
        nn.BatchNorm2d(c_out),
        nn.SiLU(inplace=True),
    )


class EdgeRefiner(nn.Module):
    """U-Net that corrects the disc-edge mask on the zoom crop (:mod:`sunkit.seg.refine`).

    Parameters
    ----------
    width : int
        Channels of the full-resolution level (doubled at each of the first three downsamplings).
    size : int
        Side ``R`` (px) the crop is resized to.
    threshold : float
        Probability above which a refined pixel is disc edge.
    """

    def __init__(self, width: int = 12, size: int = 192, threshold: float = 0.5) -> None:
        super().__init__()
        if size % 16 or size < 32:
            raise ValidationError(f"size: expected a multiple of 16 >= 32, got {size!r}")
        if not 0.0 < threshold < 1.0:
            raise ValidationError(f"threshold: expected a probability in (0, 1), got {threshold!r}")
        w = int(width)
        self.width, self.size, self.threshold = w, int(size), float(threshold)
        self.meta: dict = {}  # training record (load_refiner fills it)
        self.source: str | None = None  # the file it was loaded from
        self.stem = _block(5, w)
        self.down = nn.ModuleList([
            nn.Sequential(_block(w, 2 * w, stride=2), _block(2 * w, 2 * w)),
            nn.Sequential(_block(2 * w, 4 * w, stride=2), _block(4 * w, 4 * w)),
            nn.Sequential(_block(4 * w, 8 * w, stride=2), _block(8 * w, 8 * w, dilation=2)),
            nn.Sequential(_block(8 * w, 8 * w, stride=2), _block(8 * w, 8 * w, dilation=2)),
        ])
        self.up = nn.ModuleList([
            _block(16 * w, 4 * w),  # R/8: bottleneck up + level 3
            _block(8 * w, 2 * w),  # R/4
            _block(4 * w, w),  # R/2
            _block(2 * w, w),  # R
        ])
        self.head = nn.Conv2d(w, 1, 1)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``[B, 5, R, R]`` (RGB in [0, 1], surface and edge probabilities) -> ``[B, 1, R, R]`` edge logits."""
        prior = torch.logit(x[:, 4:5].clamp(_PRIOR_EPS, 1 - _PRIOR_EPS))
        skips = [self.stem(x)]
        for d in self.down:
            skips.append(d(skips[-1]))
        y = skips.pop()
        for u in self.up:
            s = skips.pop()
            y = u(torch.cat([F.interpolate(y, size=s.shape[-2:], mode="bilinear", align_corners=False), s], 1))
        return prior + self.head(y)

    @torch.inference_mode()
    def refine_logits(self, crop: np.ndarray, probs: dict[int, np.ndarray]) -> np.ndarray | None:
        """Refined disc-edge logits on the crop.

        Parameters
        ----------
        crop : (S, S, 3) uint8
            The zoom crop (RGB).
        probs : dict of int to (S, S) float32
            The model's mask probabilities per class (:attr:`sunkit.seg.result.CropPrediction.probs`).

        Returns
        -------
        (S, S) float32 or None
            Logits resized bilinearly to the crop; None when the model found no disc edge.
        """
        if EDGE not in probs:
            return None
        self.eval()
        x = refiner_input(crop, probs, self.size)
        dev = next(self.parameters()).device
        logit = self(torch.from_numpy(x[None]).to(dev).float())[0, 0].float().cpu().numpy()
        return resize_map(logit, crop.shape[:2]).astype(np.float32)

    def apply(self, crop: np.ndarray, result: SegResult, probs: dict[int, np.ndarray]) -> SegResult:
        """Replace the mask of ``result``'s best disc-edge detection by the refined one.

        Parameters
        ----------
        crop : (S, S, 3) uint8
        result : SegResult
            The crop's detections (crop pixels).
        probs : dict of int to (S, S) float32
            The model's mask probabilities per class.

        Returns
        -------
        SegResult
            ``result`` with that detection's mask and box from the refined probabilities (the
            detection dropped if nothing is left); unchanged when there is no disc edge.
        """
        idx = np.flatnonzero(result.classes == EDGE)
        logit = self.refine_logits(crop, probs)
        if logit is None or len(idx) == 0:
            return result
        k = int(idx[0])
        mask = logit > math.log(self.threshold / (1 - self.threshold))
        inst = result.instance_masks.copy()
        boxes = result.boxes.copy()
        keep = np.ones(len(result.scores), bool)
        if mask.any():
            inst[k] = mask
            rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
            boxes[k] = [cols[0], rows[0], cols[-1] + 1, rows[-1] + 1]
        else:
            keep[k] = False
        return SegResult.from_detections(inst[keep], boxes[keep], result.scores[keep], result.classes[keep],
                                         result.masks.shape[0], result.merge)


def resize_map(a: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Resize a 2-D or (H, W, C) array to ``shape`` (H, W): area averaging when shrinking, bilinear
    when enlarging (the array itself when it already has that size)."""
    import cv2  # heavy: only when an array is resized

    h, w = shape
    if a.shape[:2] == (h, w):
        return a
    shrink = a.shape[0] > h
    interp = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
    return cv2.resize(a, (w, h), interpolation=interp)


def refiner_input(crop: np.ndarray, probs: dict[int, np.ndarray], size: int) -> np.ndarray:
    """The refiner's input for one crop.

    Parameters
    ----------
    crop : (S, S, 3) uint8
        RGB crop.
    probs : dict of int to (S, S) float32
        Model mask probabilities per class; a missing class is all 0.
    size : int
        Side ``R`` of the refiner input.

    Returns
    -------
    (5, R, R) float32
        RGB in [0, 1], surface probability, edge probability.
    """
    crop = np.asarray(crop)
    if crop.ndim != 3 or crop.shape[2] != 3:
        raise ValidationError(f"crop: expected (S, S, 3) RGB, got {crop.shape}")
    s = crop.shape[:2]
    rgb = resize_map(crop, (size, size)).astype(np.float32) / 255.0
    chans = [rgb.transpose(2, 0, 1)]
    for c in (SURFACE, EDGE):
        p = probs.get(c)
        p = np.zeros(s, np.float32) if p is None else np.asarray(p, np.float32)
        chans.append(resize_map(p, (size, size))[None])
    return np.concatenate(chans, 0).astype(np.float32)


def save_refiner(model: EdgeRefiner, path: str | os.PathLike[str], meta: dict | None = None) -> Path:
    """Write a refiner (fp32 state, config and ``meta``) atomically to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "kind": "sunkit-edge-refiner",
        "config": {"width": model.width, "size": model.size, "threshold": model.threshold},
        "state": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "meta": dict(meta or {}),
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def load_refiner(path: str | os.PathLike[str], *, device: str = "cpu") -> EdgeRefiner:
    """Load a refiner written by :func:`save_refiner` (eval mode, BatchNorm kept).

    Raises
    ------
    ModelError
        The file is missing, unreadable or not a refiner.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: refiner weights not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, ValueError, OSError, pickle.UnpicklingError) as e:
        raise ModelError(f"{path}: cannot read refiner weights ({e})") from e
    if not isinstance(payload, dict) or payload.get("kind") != "sunkit-edge-refiner":
        raise ModelError(f"{path}: not a sunkit edge refiner (kind {payload.get('kind') if isinstance(payload, dict) else None!r})")
    model = EdgeRefiner(**payload["config"])
    try:
        model.load_state_dict(payload["state"])
    except RuntimeError as e:
        raise ModelError(f"{path}: refiner state does not fit its config ({e})") from e
    model.meta = payload.get("meta", {})
    model.source = str(path)
    return model.to(device).eval()
