"""Mask logits to masks at the original image resolution: resampling, box crops, guided filter.

The model's mask logits ``coeffs . proto`` live on the prototype grid (1/4 of the letterboxed
input). :func:`resample_logits` maps each original pixel centre exactly into that grid and
interpolates bilinearly (the same as cropping the letterbox padding and upsampling with
``align_corners=False``, without rounding the padding to whole prototype cells).
:func:`masks_in_boxes` does the same only inside each detection box and thresholds the probability;
:func:`soft_masks_in_boxes` also returns the probabilities of chosen detections. :func:`paste_result`
moves a result computed on a crop back into the whole image.

The arithmetic is numpy, so the predictor needs no torch; torch tensors are accepted too (a tensor
into :func:`crop_to_boxes` comes back as a tensor, for training's validation).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.special import expit

from sunkit.seg.letterbox import content_window
from sunkit.seg.result import BoxMasks, BoxProbability, SegResult

__all__ = [
    "crop_to_boxes",
    "guided_filter",
    "masks_in_boxes",
    "paste_result",
    "resample_logits",
    "soft_masks_in_boxes",
]


@dataclass(frozen=True, eq=False)
class _Taps:
    """Bilinear taps along one axis: output pixel ``i`` is ``(1 - w1[i]) * in[i0[i]] + w1[i] * in[i1[i]]``."""

    i0: np.ndarray  # (n_out,) int64
    i1: np.ndarray  # (n_out,) int64
    w1: np.ndarray  # (n_out,) float

    def astype(self, dtype) -> _Taps:
        return _Taps(self.i0, self.i1, self.w1.astype(dtype))

    def sub(self, start: int, stop: int) -> _Taps:
        """The taps of output pixels ``start .. stop - 1``."""
        return _Taps(self.i0[start:stop], self.i1[start:stop], self.w1[start:stop])


def _interp_taps(n_out: int, scale: float, offset: float, lo: int, hi: int) -> _Taps:
    """Bilinear taps from an input grid to the centres of ``n_out`` output pixels.

    Output pixel ``i`` (centre ``i + 0.5``) sits at input position ``(i + 0.5) * scale + offset`` in
    pixel-edge units; the source is clamped to the centres of input cells ``lo .. hi - 1`` (what
    cropping the padding and upsampling with ``align_corners=False`` does at the borders).
    """
    s = (np.arange(n_out, dtype=np.float64) + 0.5) * scale + offset - 0.5  # input pixel-centre units
    s = s.clip(lo, hi - 1)
    i0 = np.floor(s).astype(np.int64).clip(lo, hi - 1)
    i1 = (i0 + 1).clip(max=hi - 1)
    return _Taps(i0, i1, s - i0)


@dataclass(frozen=True, eq=False)
class _GridTaps:
    """Row and column taps from the prototype grid to the original image."""

    rows: _Taps
    cols: _Taps


def _array(x) -> np.ndarray:
    """``x`` as a numpy array (a torch tensor is detached and copied to the CPU first)."""
    if type(x).__module__.startswith("torch"):
        x = x.detach().cpu().numpy()
    return np.asarray(x)


def _taps(logits: np.ndarray, ratio, pad, orig_shape, proto_stride: float) -> _GridTaps:
    _, hp, wp = logits.shape
    h0, w0 = int(orig_shape[0]), int(orig_shape[1])
    top, left, bottom, right = content_window(ratio, pad, (h0, w0), scale=1.0 / proto_stride)
    bottom, right = min(bottom, hp), min(right, wp)
    ty = _interp_taps(h0, ratio[1] / proto_stride, pad[1] / proto_stride, top, bottom)
    tx = _interp_taps(w0, ratio[0] / proto_stride, pad[0] / proto_stride, left, right)
    return _GridTaps(ty.astype(logits.dtype), tx.astype(logits.dtype))


def _bilinear(grid: np.ndarray, ty: _Taps, tx: _Taps) -> np.ndarray:
    """Separable bilinear sampling of ``(..., h, w)`` with row taps ``ty`` and column taps ``tx``."""
    cols = grid[..., tx.i0] * (1 - tx.w1) + grid[..., tx.i1] * tx.w1  # [..., h, W']
    return cols[..., ty.i0, :] * (1 - ty.w1)[:, None] + cols[..., ty.i1, :] * ty.w1[:, None]  # [..., H', W']


def resample_logits(
    logits: np.ndarray,
    ratio: tuple[float, float],
    pad: tuple[float, float],
    orig_shape: tuple[int, int],
    *,
    proto_stride: float = 4.0,
) -> np.ndarray:
    """Resample prototype-grid mask logits to the original image (bilinear, exact letterbox inverse).

    Parameters
    ----------
    logits : (N, h, w) float array
        Mask logits on the prototype grid (1/4 of the letterboxed input).
    ratio, pad
        Letterbox geometry from :func:`sunkit.seg.letterbox.letterbox`.
    orig_shape : (H, W)
        Original image size.
    proto_stride : float
        Letterboxed pixels per prototype cell (4).

    Returns
    -------
    (N, H, W) float array, the dtype of ``logits``
        Logits at every original pixel centre. Sampling is clamped to the prototype cells that
        hold image content (the padding is cropped, as in the reference).
    """
    logits = _array(logits)
    taps = _taps(logits, ratio, pad, orig_shape, proto_stride)
    return _bilinear(logits, taps.rows, taps.cols)



def masks_in_boxes(
    logits: np.ndarray,
    boxes: np.ndarray,
    ratio: tuple[float, float],
    pad: tuple[float, float],
    orig_shape: tuple[int, int],
    *,
    proto_stride: float = 4.0,
    guide: np.ndarray | None = None,
    refine: np.ndarray | None = None,
    radius_px: int = 8,
    eps: float = 1e-3,
    thresholds: np.ndarray | None = None,
) -> np.ndarray:
    """Binary masks at the original resolution, resampled only inside each box.

    Equal to ``crop_to_boxes(resample_logits(logits, ...), boxes) > 0`` but evaluates the bilinear
    resampling only on the pixels of each box, so many or large detections stay cheap.

    Parameters
    ----------
    logits : (N, h, w) float array
        Prototype-grid mask logits.
    boxes : (N, 4) array
        ``x1, y1, x2, y2`` in original pixels (pixel centre inside ``[x1, x2) x [y1, y2)`` is kept).
    ratio, pad, orig_shape, proto_stride
        As for :func:`resample_logits`.
    guide : (H, W, 3) uint8, optional
        When given, the mask probabilities are refined with a guided filter (:func:`guided_filter`)
        using this image before thresholding at 0.5 (experimental; off by default).
    refine : (N,) bool, optional
        Which detections to refine with ``guide`` (default all).
    radius_px, eps
        Guided-filter window radius (original pixels) and regularisation.
    thresholds : (N,) float, optional
        Mask probability threshold of each detection (default 0.5, i.e. logit 0).

    Returns
    -------
    (N, H, W) bool
    """
    return soft_masks_in_boxes(logits, boxes, ratio, pad, orig_shape, proto_stride=proto_stride, guide=guide,
                               refine=refine, radius_px=radius_px, eps=eps, thresholds=thresholds).masks


def soft_masks_in_boxes(
    logits: np.ndarray,
    boxes: np.ndarray,
    ratio: tuple[float, float],
    pad: tuple[float, float],
    orig_shape: tuple[int, int],
    *,
    proto_stride: float = 4.0,
    guide: np.ndarray | None = None,
    refine: np.ndarray | None = None,
    radius_px: int = 8,
    eps: float = 1e-3,
    thresholds: np.ndarray | None = None,
    soft: Sequence[int] = (),
) -> BoxMasks:
    """Masks as :func:`masks_in_boxes`, and the mask probabilities of the detections in ``soft``.

    Parameters
    ----------
    logits, boxes, ratio, pad, orig_shape, proto_stride, guide, refine, radius_px, eps, thresholds
        As for :func:`masks_in_boxes`.
    soft : sequence of int
        Detections whose mask probabilities inside the box are returned. Their masks are the
        probabilities thresholded (the others compare the logit with the threshold's logit).

    Returns
    -------
    BoxMasks
        ``masks`` (N, H, W) bool, and ``probs``: for each detection ``k`` in ``soft`` with a non-empty
        box, its (h_box, w_box) float32 probabilities from pixel ``row0, col0``.
    """
    logits = _array(logits)
    n = logits.shape[0]
    thr = np.full(n, 0.5) if thresholds is None else np.asarray(thresholds, dtype=np.float64)
    probs: dict[int, BoxProbability] = {}
    h0, w0 = int(orig_shape[0]), int(orig_shape[1])
    taps = _taps(logits, ratio, pad, orig_shape, proto_stride)
    out = np.zeros((n, h0, w0), dtype=bool)
    b = _array(boxes).astype(np.float64)
    for k in range(n):
        c0, c1 = (int(np.clip(np.ceil(v - 0.5), 0, w0)) for v in (b[k, 0], b[k, 2]))
        r0, r1 = (int(np.clip(np.ceil(v - 0.5), 0, h0)) for v in (b[k, 1], b[k, 3]))
        if c1 <= c0 or r1 <= r0:
            continue
        if guide is None or (refine is not None and not refine[k]):
            lg = _bilinear(logits[k], taps.rows.sub(r0, r1), taps.cols.sub(c0, c1))  # [h_box, w_box]
            if k in soft:
                p = expit(lg).astype(np.float32)
                probs[k] = BoxProbability(r0, c0, p)
                out[k, r0:r1, c0:c1] = p > thr[k]
            else:
                out[k, r0:r1, c0:c1] = lg > _logit(thr[k])
            continue
        m = 2 * radius_px  # context around the box for the filter windows
        y0, y1, x0, x1 = max(r0 - m, 0), min(r1 + m, h0), max(c0 - m, 0), min(c1 + m, w0)
        prob = expit(_bilinear(logits[k], taps.rows.sub(y0, y1), taps.cols.sub(x0, x1))).astype(np.float32)
        q = guided_filter(guide[y0:y1, x0:x1], prob, radius_px=radius_px, eps=eps)
        q = q[r0 - y0 : r1 - y0, c0 - x0 : c1 - x0]
        out[k, r0:r1, c0:c1] = q > thr[k]
        if k in soft:
            probs[k] = BoxProbability(r0, c0, np.clip(q, 0.0, 1.0).astype(np.float32))
    return BoxMasks(out, probs)


def _logit(p: float) -> float:
    """Logit of a probability in (0, 1) (0.5 -> 0 exactly)."""
    return 0.0 if p == 0.5 else float(np.log(p / (1.0 - p)))


def guided_filter(guide: np.ndarray, src: np.ndarray, *, radius_px: int = 8, eps: float = 1e-3) -> np.ndarray:
    """Colour guided filter (He, Sun and Tang 2010): edge-aware smoothing of ``src`` following ``guide``.

    Parameters
    ----------
    guide : (H, W, 3) uint8
        Guide image (RGB).
    src : (H, W) float32
        Image to filter (mask probabilities in [0, 1]).
    radius_px : int
        Window radius in pixels (box of ``2 r + 1``).
    eps : float
        Regularisation of the local linear model (guide scaled to [0, 1]).

    Returns
    -------
    (H, W) float32
    """
    import cv2

    g = guide.astype(np.float32) / 255.0
    k = (2 * int(radius_px) + 1,) * 2

    def box(a):
        return cv2.boxFilter(a, -1, k, borderType=cv2.BORDER_REFLECT)

    mean_i = np.stack([box(g[..., c]) for c in range(3)], -1)  # [H, W, 3]
    mean_p = box(src)
    cov_ip = np.stack([box(g[..., c] * src) for c in range(3)], -1) - mean_i * mean_p[..., None]
    var = np.empty(src.shape + (3, 3), np.float32)
    for a in range(3):
        for b in range(a, 3):
            v = box(g[..., a] * g[..., b]) - mean_i[..., a] * mean_i[..., b]
            var[..., a, b] = var[..., b, a] = v
    var += eps * np.eye(3, dtype=np.float32)
    coef = np.linalg.solve(var, cov_ip[..., None])[..., 0]  # [H, W, 3]
    offset = mean_p - (coef * mean_i).sum(-1)
    mean_a = np.stack([box(coef[..., c]) for c in range(3)], -1)
    return (mean_a * g).sum(-1) + box(offset)


def crop_to_boxes(masks, boxes):
    """Zero ``(N, H, W)`` masks (or logits) outside their boxes.

    Parameters
    ----------
    masks : (N, H, W) array or tensor
    boxes : (N, 4) array or tensor
        ``x1, y1, x2, y2`` in the pixel units of ``masks``; pixel ``(r, c)`` is kept when its centre
        ``(c + 0.5, r + 0.5)`` lies in ``[x1, x2) x [y1, y2)``.

    Returns
    -------
    (N, H, W), the type and dtype of ``masks``
    """
    tensor = type(masks).__module__.startswith("torch")
    m, b = _array(masks), _array(boxes)
    _, h, w = m.shape
    cx = np.arange(w, dtype=b.dtype)[None, None, :] + 0.5
    cy = np.arange(h, dtype=b.dtype)[None, :, None] + 0.5
    x1, y1, x2, y2 = (b[:, i, None, None] for i in range(4))
    inside = (cx >= x1) & (cx < x2) & (cy >= y1) & (cy < y2)
    out = m * inside.astype(m.dtype) if m.dtype != bool else m & inside
    if tensor:
        import torch  # only when a tensor came in

        return torch.from_numpy(np.ascontiguousarray(out)).to(masks.device)
    return out



def paste_result(res: SegResult, origin: tuple[int, int], shape: tuple[int, int]) -> SegResult:
    """Move a result computed on a crop into the whole image.

    Parameters
    ----------
    res : SegResult
        Detections in crop pixels (masks ``(C, S, S)``).
    origin : (int, int)
        Image pixel ``(x0, y0)`` of the crop's top-left pixel (may lie outside the image).
    shape : (int, int)
        Image size ``(H, W)``.

    Returns
    -------
    SegResult
        Masks cut to the image, boxes shifted and clipped to it; detections left with an empty mask
        are dropped.
    """
    h0, w0 = shape
    x0, y0 = origin
    side_h, side_w = res.masks.shape[1:]
    sx0, sy0, sx1, sy1 = max(x0, 0), max(y0, 0), min(x0 + side_w, w0), min(y0 + side_h, h0)

    def place(m: np.ndarray) -> np.ndarray:
        out = np.zeros((m.shape[0], h0, w0), dtype=bool)
        if sx1 > sx0 and sy1 > sy0:
            out[:, sy0:sy1, sx0:sx1] = m[:, sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0]
        return out

    inst = place(res.instance_masks)
    keep = inst.reshape(len(inst), h0 * w0).any(1)
    boxes = res.boxes[keep] + np.array([x0, y0, x0, y0], dtype=np.float64)
    boxes = np.clip(boxes, 0, [w0, h0, w0, h0])
    return SegResult(place(res.masks), boxes, res.scores[keep], res.classes[keep], inst[keep], res.merge)


def inside_crop(boxes: np.ndarray, side_px: int, origin: tuple[int, int], shape: tuple[int, int],
                margin_px: float = 2.0) -> np.ndarray:
    """(N,) bool: boxes (crop pixels) that no border of the crop cuts, a border on the image's own
    edge excepted (there the whole image's pass is cut the same way).

    Parameters
    ----------
    boxes : (N, 4) float
        ``x1, y1, x2, y2`` in crop pixels.
    side_px : int
        The square crop's side (px).
    origin : (int, int)
        Image pixel ``(x0, y0)`` of the crop's top-left pixel.
    shape : (int, int)
        Image size ``(H, W)``.
    margin_px : float
        A box edge this close to a crop border counts as cut by it.
    """
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    x0, y0 = origin
    h0, w0 = shape
    lo_x, lo_y = (margin_px if x0 > 0 else -np.inf), (margin_px if y0 > 0 else -np.inf)
    hi_x = side_px - margin_px if x0 + side_px < w0 else np.inf
    hi_y = side_px - margin_px if y0 + side_px < h0 else np.inf
    return (b[:, 0] > lo_x) & (b[:, 1] > lo_y) & (b[:, 2] < hi_x) & (b[:, 3] < hi_y)
