"""Segmentation inference: a :class:`Predictor` around a trained model, and ``sunkit segment``.

Pipeline of :meth:`Predictor.predict` (MODEL_SPEC §6, ``retina_masks=True``):

1. letterbox the RGB image to ``imgsz`` (aspect kept, grey padding; ``auto`` pads only to a multiple of 32);
2. forward pass in eval mode: ``preds [1, 4+nc+32, A]`` and ``proto [1, 32, h/4, w/4]``;
3. NMS: confidence ``conf`` (0.25), best class per box, class-aware, IoU 0.7, at most 300 detections;
4. boxes mapped back to the original image (padding removed, divided by the gain, clipped);
5. mask logits ``coeffs · proto`` resampled **at the original image resolution**: each original pixel
   centre is mapped exactly into the prototype grid and the logits are interpolated bilinearly (the
   same as cropping the letterbox padding and upsampling with ``align_corners=False``, without the
   rounding of the padding to whole prototype cells); then cropped by the box (pixel centre inside)
   and thresholded at logit 0 (sigmoid 0.5). Detections whose mask is empty are dropped.

Two-pass ("zoom") prediction, for weights trained with zoom crops
(:attr:`sunkit.seg.augment.AugmentConfig.zoom`): the pass above finds the head in the whole image;
a square crop around it (side ``zoom_margin`` x the long side of the head box, cut by
:func:`sunkit.seg.letterbox.crop_square`) is segmented by a second pass, and its masks and boxes are
placed back into the original image. At 320 px a whole 640x480 image leaves a 10 mm rim at 1 m about
0.75 prototype cells high; the crop magnifies the head about 3.5x, so the thin rim survives. The
first pass places the crop from detections down to ``zoom_conf`` (0.05): a small or distant head is
often found only weakly in the whole image and confidently in the crop. When the crop yields
nothing, the first pass's detections above ``conf`` are returned.

Test-time flip (``flip_tta``) and mask thresholds (``mask_threshold``): the (second-pass) image is
also segmented mirrored left-right and each class's best detection is fused with its mirror image
(mask probabilities averaged, then thresholded per class). The deployed defaults,
:data:`DEFAULT_FLIP_TTA` and :data:`DEFAULT_MASK_THRESHOLD` (edge at 0.6), were chosen on held-out
scenes (``benchmarks/seg_tuning.md``).

Edge refiner (``refiner``, :mod:`sunkit.seg.refine`; a sunkit addition): after the second pass, a
small U-Net looks at the zoom crop and the model's mask probabilities and replaces the mask of the
best disc-edge detection by its own. :func:`load_predictor` uses :data:`DEFAULT_REFINER` by default
only with the weights it was trained on. :meth:`Predictor.predict_crop` returns the second pass with
its probabilities, the refiner's training data.

Class masks: :attr:`SegResult.masks` holds one mask per class. With ``merge="best"`` (default) it is
the mask of the class's highest-confidence detection: the model is trained with all fragments of a
class in a capture as ONE instance, so a second detection of the same class is a duplicate or a false
positive (another head in the background), and keeping it would move the measured disc. With
``merge="union"`` it is the union of every detection of that class above ``conf``.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from sunkit.errors import CaptureError, DataFileError, ModelError, SunkitError, ValidationError
from sunkit.io import CLASS_NAMES, LabelInstance, polygons_from_mask, read_color, read_samples, write_labels
from sunkit.io import write_samples as _write_samples
from sunkit.seg.letterbox import content_window, crop_square, letterbox, scale_boxes
from sunkit.seg.nms import non_max_suppression

__all__ = [
    "DEFAULT_FLIP_TTA",
    "DEFAULT_MASK_THRESHOLD",
    "DEFAULT_REFINER",
    "DEFAULT_WEIGHTS",
    "MERGE_MODES",
    "CropPrediction",
    "SegResult",
    "Predictor",
    "crop_to_boxes",
    "guided_filter",
    "head_box",
    "load_predictor",
    "masks_in_boxes",
    "resample_logits",
    "segment_samples",
]

logger = logging.getLogger(__name__)

#: The shipped weights (``sunkit/weights/mbla-yolo.pt``).
DEFAULT_WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "mbla-yolo.pt"
#: The shipped second-stage edge refiner (:mod:`sunkit.seg.refine`), used by default only with the
#: weights it was trained on (their SHA-256 is in its metadata); absent means no refiner.
DEFAULT_REFINER = Path(__file__).resolve().parents[1] / "weights" / "edge-refiner.pt"
MERGE_MODES = ("best", "union")
#: Deployed test-time flip (:func:`load_predictor`, ``sunkit segment``, ``sunkit measure --masks model``).
#: Chosen, with :data:`DEFAULT_MASK_THRESHOLD`, on held-out scenes (the ``train`` card's val split and
#: 120 plants of another seed, never the ``benchmark`` card): the end-to-end thickness MAPE fell from
#: 30.2 % to 21.1 % with the stage-2 weights and from 21.9 % to 16.8 % with the stage-3 ones (shipped
#: in session 4; the stage-5 weights shipped since were scored with these settings,
#: ``benchmarks/seg_tuning.md``).
DEFAULT_FLIP_TTA = True
#: Deployed mask probability thresholds per dataset class (disc_surface, disc_edge): the edge's is
#: raised above the reference 0.5 because the rim thickness is the extent of the edge mask, and a
#: mask that spills onto petals or the back of the head widens it.
DEFAULT_MASK_THRESHOLD = (0.5, 0.6)


@dataclass(frozen=True, eq=False)
class SegResult:
    """Segmentation of one image, in original image pixels.

    Attributes
    ----------
    masks : (C, H, W) bool
        One mask per dataset class (0 disc_surface, 1 disc_edge); see ``merge``.
    boxes : (N, 4) float64
        Detection boxes ``x1, y1, x2, y2`` in original pixels, sorted by descending score.
    scores : (N,) float64
        Detection confidences.
    classes : (N,) int64
        Dataset class of each detection.
    instance_masks : (N, H, W) bool
        Mask of each detection (logit > 0 inside its box).
    merge : {"best", "union"}
        How ``masks`` was made from the detections: the best detection per class, or their union.
    """

    masks: np.ndarray = field(repr=False)
    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    instance_masks: np.ndarray = field(repr=False)
    merge: str = "best"

    def class_score(self, cls: int) -> float | None:
        """Highest confidence among the detections of ``cls``; None when the class was not found."""
        sel = self.classes == cls
        return float(self.scores[sel].max()) if sel.any() else None

    def to_label_instances(self, *, min_area_px: float = 4.0) -> list[LabelInstance]:
        """YOLO-seg instances of the class masks, with confidence.

        Each class mask of :attr:`masks` becomes one polygon per connected fragment (the contract's
        fragments-of-one-region convention), all carrying the class's best detection score, so that
        rasterising the written labels gives back :attr:`masks` (up to the polygon tracing).

        Parameters
        ----------
        min_area_px : float
            Fragments smaller than this (pixels) are dropped.

        Returns
        -------
        list of LabelInstance
            Polygons normalised to [0, 1] by the image width and height, class order.
        """
        out: list[LabelInstance] = []
        for cls in range(self.masks.shape[0]):
            score = self.class_score(cls)
            if score is None or not self.masks[cls].any():
                continue
            for poly in polygons_from_mask(self.masks[cls], min_area_px=min_area_px):
                out.append(LabelInstance(cls, poly, round(score, 5)))
        return out

    def to_dict(self) -> dict:
        """Summary row: number of detections, then per class its best score and mask area in pixels."""
        row: dict = {"n_detections": int(len(self.scores))}
        for cls in range(self.masks.shape[0]):
            name = CLASS_NAMES[cls] if cls < len(CLASS_NAMES) else str(cls)
            row[f"{name}_conf"] = self.class_score(cls)
            row[f"{name}_area_px"] = int(self.masks[cls].sum())
        return row


def _interp_taps(n_out: int, scale: float, offset: float, lo: int, hi: int):
    """Bilinear taps from an input grid to output pixel centres: ``(i0, i1, w1)``, each (n_out,).

    Output pixel ``i`` (centre ``i + 0.5``) sits at input position ``(i + 0.5) * scale + offset`` in
    pixel-edge units; the source is clamped to the centres of input cells ``lo .. hi - 1`` (what
    cropping the padding and upsampling with ``align_corners=False`` does at the borders). The value at
    ``i`` is ``(1 - w1) * in[i0] + w1 * in[i1]``.
    """
    s = (torch.arange(n_out, dtype=torch.float64) + 0.5) * scale + offset - 0.5  # input pixel-centre units
    s = s.clamp(lo, hi - 1)
    i0 = s.floor().long().clamp(lo, hi - 1)
    i1 = (i0 + 1).clamp(max=hi - 1)
    return i0, i1, s - i0


def _taps(logits: torch.Tensor, ratio, pad, orig_shape, proto_stride: float):
    _, hp, wp = logits.shape
    h0, w0 = int(orig_shape[0]), int(orig_shape[1])
    top, left, bottom, right = content_window(ratio, pad, (h0, w0), scale=1.0 / proto_stride)
    bottom, right = min(bottom, hp), min(right, wp)
    ty = _interp_taps(h0, ratio[1] / proto_stride, pad[1] / proto_stride, top, bottom)
    tx = _interp_taps(w0, ratio[0] / proto_stride, pad[0] / proto_stride, left, right)
    dev, dt = logits.device, logits.dtype
    return tuple(t.to(dev) if k < 2 else t.to(dev, dt) for k, t in enumerate(ty)), tuple(
        t.to(dev) if k < 2 else t.to(dev, dt) for k, t in enumerate(tx))


def _bilinear(grid: torch.Tensor, ty, tx) -> torch.Tensor:
    """Separable bilinear sampling of ``(..., h, w)`` with row taps ``ty`` and column taps ``tx``."""
    (y0, y1, wy), (x0, x1, wx) = ty, tx
    cols = grid[..., x0] * (1 - wx) + grid[..., x1] * wx  # [..., h, W']
    return cols[..., y0, :] * (1 - wy)[:, None] + cols[..., y1, :] * wy[:, None]  # [..., H', W']


def resample_logits(
    logits: torch.Tensor,
    ratio: tuple[float, float],
    pad: tuple[float, float],
    orig_shape: tuple[int, int],
    *,
    proto_stride: float = 4.0,
) -> torch.Tensor:
    """Resample prototype-grid mask logits to the original image (bilinear, exact letterbox inverse).

    Parameters
    ----------
    logits : (N, h, w) float tensor
        Mask logits on the prototype grid (1/4 of the letterboxed input).
    ratio, pad
        Letterbox geometry from :func:`sunkit.seg.letterbox.letterbox`.
    orig_shape : (H, W)
        Original image size.
    proto_stride : float
        Letterboxed pixels per prototype cell (4).

    Returns
    -------
    (N, H, W) float tensor
        Logits at every original pixel centre. Sampling is clamped to the prototype cells that
        hold image content (the padding is cropped, as in the reference).
    """
    ty, tx = _taps(logits, ratio, pad, orig_shape, proto_stride)
    return _bilinear(logits, ty, tx)


def masks_in_boxes(
    logits: torch.Tensor,
    boxes: torch.Tensor,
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
) -> np.ndarray | tuple[np.ndarray, dict[int, tuple[int, int, np.ndarray]]]:
    """Binary masks at the original resolution, resampled only inside each box.

    Equal to ``crop_to_boxes(resample_logits(logits, ...), boxes) > 0`` but evaluates the bilinear
    resampling only on the pixels of each box, so many or large detections stay cheap.

    Parameters
    ----------
    logits : (N, h, w) float tensor
        Prototype-grid mask logits.
    boxes : (N, 4) tensor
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
    soft : sequence of int
        Detections whose mask probabilities inside the box are returned as well.

    Returns
    -------
    (N, H, W) bool
        Without ``soft``.
    (N, H, W) bool, dict
        With ``soft``: also ``{k: (row0, col0, (h_box, w_box) float32 probabilities)}`` for each
        detection ``k`` in ``soft`` (box pixels from ``row0, col0``; empty boxes left out).
    """
    n = logits.shape[0]
    thr = np.full(n, 0.5) if thresholds is None else np.asarray(thresholds, dtype=np.float64)
    probs: dict[int, tuple[int, int, np.ndarray]] = {}
    h0, w0 = int(orig_shape[0]), int(orig_shape[1])
    ty, tx = _taps(logits, ratio, pad, orig_shape, proto_stride)
    out = np.zeros((n, h0, w0), dtype=bool)
    b = boxes.detach().double().cpu().numpy()
    for k in range(n):
        c0, c1 = (int(np.clip(np.ceil(v - 0.5), 0, w0)) for v in (b[k, 0], b[k, 2]))
        r0, r1 = (int(np.clip(np.ceil(v - 0.5), 0, h0)) for v in (b[k, 1], b[k, 3]))
        if c1 <= c0 or r1 <= r0:
            continue
        if guide is None or (refine is not None and not refine[k]):
            sub_y = tuple(t[r0:r1] for t in ty)
            sub_x = tuple(t[c0:c1] for t in tx)
            lg = _bilinear(logits[k], sub_y, sub_x)  # [h_box, w_box]
            if k in soft:
                p = torch.sigmoid(lg).cpu().numpy().astype(np.float32)
                probs[k] = (r0, c0, p)
                out[k, r0:r1, c0:c1] = p > thr[k]
            else:
                out[k, r0:r1, c0:c1] = (lg > _logit(thr[k])).cpu().numpy()
            continue
        m = 2 * radius_px  # context around the box for the filter windows
        y0, y1, x0, x1 = max(r0 - m, 0), min(r1 + m, h0), max(c0 - m, 0), min(c1 + m, w0)
        sub_y = tuple(t[y0:y1] for t in ty)
        sub_x = tuple(t[x0:x1] for t in tx)
        prob = torch.sigmoid(_bilinear(logits[k], sub_y, sub_x)).cpu().numpy().astype(np.float32)
        q = guided_filter(guide[y0:y1, x0:x1], prob, radius_px=radius_px, eps=eps)
        q = q[r0 - y0 : r1 - y0, c0 - x0 : c1 - x0]
        out[k, r0:r1, c0:c1] = q > thr[k]
        if k in soft:
            probs[k] = (r0, c0, np.clip(q, 0.0, 1.0).astype(np.float32))
    return (out, probs) if len(soft) else out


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


def crop_to_boxes(masks: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """Zero ``(N, H, W)`` masks (or logits) outside their boxes.

    Parameters
    ----------
    masks : (N, H, W) tensor
    boxes : (N, 4) tensor
        ``x1, y1, x2, y2`` in the pixel units of ``masks``; pixel ``(r, c)`` is kept when its centre
        ``(c + 0.5, r + 0.5)`` lies in ``[x1, x2) x [y1, y2)``.

    Returns
    -------
    (N, H, W) tensor, same dtype
    """
    _, h, w = masks.shape
    cx = torch.arange(w, device=masks.device, dtype=boxes.dtype)[None, None, :] + 0.5
    cy = torch.arange(h, device=masks.device, dtype=boxes.dtype)[None, :, None] + 0.5
    x1, y1, x2, y2 = (boxes[:, i, None, None] for i in range(4))
    inside = (cx >= x1) & (cx < x2) & (cy >= y1) & (cy < y2)
    return masks * inside


@dataclass(frozen=True, eq=False)
class CropPrediction:
    """The second (zoom) pass of :class:`Predictor` on its crop, before any refiner.

    Attributes
    ----------
    crop : (S, S, 3) uint8
        The square crop (``sunkit.seg.letterbox.crop_square``).
    origin : (int, int)
        Image pixel ``(x0, y0)`` of the crop's top-left corner.
    result : SegResult
        The crop's detections, in crop pixels.
    probs : dict of int to (S, S) float32
        Mask probabilities of each detected class's best detection (0 outside its box).
    """

    crop: np.ndarray
    origin: tuple[int, int]
    result: SegResult
    probs: dict[int, np.ndarray]


class Predictor:
    """Runs a segmentation model on RGB images and returns masks at the original resolution.

    Parameters
    ----------
    model : torch.nn.Module
        Eval-mode forward ``[1, 3, h, w] -> (preds [1, 4+nc+32, A], proto [1, 32, h/4, w/4])``.
    device : str
        Torch device.
    imgsz : int
        Letterbox size in pixels (multiple of 32).
    conf : float
        Detection confidence threshold.
    iou : float
        NMS IoU threshold.
    max_det : int
        Maximum detections per image.
    classes : sequence of int, optional
        Dataset class of each model output class (e.g. ``[1]`` for an edge-only model); default
        ``0 .. nc-1``.
    num_classes : int
        Number of dataset classes in :attr:`SegResult.masks` (2).
    merge : {"best", "union"}
        How the per-class masks are made (module docstring).
    auto : bool
        Minimal (stride-multiple) letterbox padding instead of a square canvas.
    refine_classes : sequence of int
        Experimental: dataset classes whose mask probabilities are refined with a colour guided filter
        on the original image before thresholding (:func:`guided_filter`); default none. On the
        ``train`` card's val split with ground-truth prototypes at 320 px it raised the disc-surface
        IoU (front 0.956 -> 0.975) and lowered the disc-edge IoU (side 0.498 -> 0.487), hence
        ``(0,)`` is the only candidate and it is off until a trained model confirms it end to end.
    refine_radius_px : int, optional
        Guided-filter radius; default half a prototype cell in original pixels.
    refine_eps : float
        Guided-filter regularisation.
    zoom : bool
        Two-pass prediction (module docstring); for weights trained with zoom crops.
    zoom_margin : float
        Side of the second-pass crop as a multiple of the head box's long side.
    zoom_conf : float
        Confidence threshold of the first pass when it only places the crop (``conf`` if lower). A
        small or distant head, or a side view showing little disc, is often found only weakly in the
        whole image and then confidently in the magnified crop; the detections returned still pass
        ``conf``.
    flip_tta : bool
        Test-time flip: the (second-pass) image is also segmented mirrored left-right, both runs down
        to ``zoom_conf``, and each class's best detection is fused with the mirrored run's: mask
        probabilities averaged over the runs that found the class, box averaged, score averaged (0 for
        a run that missed it); the fused detections returned pass ``conf``.
    mask_threshold : float or sequence of float
        Mask probability threshold (0.5 = logit 0, the reference): one value (a float or a
        one-element sequence) for every class, or one per dataset class.
    refiner : sunkit.seg.refine.EdgeRefiner, optional
        Second-stage mask refiner applied to the zoom crop (:mod:`sunkit.seg.refine`); needs ``zoom``.
    """

    def __init__(
        self,
        model: torch.nn.Module,
        *,
        device: str = "cpu",
        imgsz: int = 640,
        conf: float = 0.25,
        iou: float = 0.7,
        max_det: int = 300,
        classes: Sequence[int] | None = None,
        num_classes: int = 2,
        merge: str = "best",
        auto: bool = True,
        refine_classes: Sequence[int] = (),
        refine_radius_px: int | None = None,
        refine_eps: float = 1e-3,
        zoom: bool = False,
        zoom_margin: float = 1.4,
        zoom_conf: float = 0.05,
        flip_tta: bool = False,
        mask_threshold: float | Sequence[float] = 0.5,
        refiner=None,
    ) -> None:
        if merge not in MERGE_MODES:
            raise ValidationError(f"merge: expected one of {', '.join(MERGE_MODES)}, got {merge!r}")
        if int(imgsz) != imgsz or imgsz < 32 or imgsz % 32:
            raise ValidationError(f"imgsz: expected a positive multiple of 32, got {imgsz!r}")
        if not 0.0 <= conf <= 1.0:
            raise ValidationError(f"conf: expected a value in [0, 1], got {conf!r}")
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.imgsz = int(imgsz)
        self.conf = float(conf)
        self.iou = float(iou)
        self.max_det = int(max_det)
        self.classes = None if classes is None else [int(c) for c in classes]
        self.num_classes = int(num_classes)
        self.merge = merge
        self.auto = bool(auto)
        self.refine_classes = tuple(int(c) for c in refine_classes)
        self.refine_radius_px = refine_radius_px
        self.refine_eps = float(refine_eps)
        if not zoom_margin >= 1.0:
            raise ValidationError(f"zoom_margin: expected a number >= 1, got {zoom_margin!r}")
        if not 0.0 <= zoom_conf <= 1.0:
            raise ValidationError(f"zoom_conf: expected a value in [0, 1], got {zoom_conf!r}")
        self.zoom = bool(zoom)
        self.zoom_margin = float(zoom_margin)
        self.zoom_conf = float(zoom_conf)
        self.flip_tta = bool(flip_tta)
        thr = np.asarray(mask_threshold, dtype=np.float64)
        if thr.ndim == 0 or thr.shape == (1,):  # one threshold for every class
            thr = np.full(self.num_classes, thr.reshape(-1)[0])
        if thr.shape != (self.num_classes,) or not ((thr > 0) & (thr < 1)).all():
            raise ValidationError(
                f"mask_threshold: expected one probability in (0, 1) or one per class ({self.num_classes}), "
                f"got {mask_threshold!r}")
        self.mask_threshold = tuple(float(t) for t in thr)
        if refiner is not None and not self.zoom:
            raise ValidationError("refiner: works on the zoom crop; it needs zoom=True")
        self.refiner = refiner

    def _forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.model(x)
        if not (isinstance(out, tuple | list) and len(out) == 2 and out[0].ndim == 3 and out[1].ndim == 4):
            raise ModelError("model: eval-mode forward must return (preds [B, 4+nc+32, A], proto [B, 32, h, w])")
        return out[0], out[1]

    @torch.inference_mode()
    def predict(self, color: np.ndarray) -> SegResult:
        """Segment one RGB image.

        Parameters
        ----------
        color : (H, W, 3) uint8
            RGB image.

        Returns
        -------
        SegResult
            Masks, boxes and scores in original image pixels.
        """
        color = _rgb(color)
        if not self.zoom:
            return self._segment(color)
        first = self._predict_once(color, conf=min(self.zoom_conf, self.conf))
        window = self.zoom_window(first)
        if window is not None:
            crop, origin = crop_square(color, *window)
            if self.refiner is None:
                res = self._segment(crop)
            else:
                res, probs = self._segment(crop, probs=True)
                res = self.refiner.apply(crop, res, probs)
            second = _paste(res, origin, color.shape[:2])
            if len(second.scores):
                return second
        return _above(first, self.conf)

    @torch.inference_mode()
    def predict_crop(self, color: np.ndarray) -> CropPrediction | None:
        """The zoom pass of :meth:`predict` on ``color`` ((H, W, 3) uint8 RGB) before any refiner,
        with its mask probabilities: a :class:`CropPrediction`, or None when the predictor does not
        zoom or the first pass finds no head."""
        color = _rgb(color)
        if not self.zoom:
            return None
        window = self.zoom_window(self._predict_once(color, conf=min(self.zoom_conf, self.conf)))
        if window is None:
            return None
        crop, origin = crop_square(color, *window)
        res, probs = self._segment(crop, probs=True)
        return CropPrediction(crop, origin, res, probs)

    def zoom_window(self, first: SegResult) -> tuple[tuple[float, float], float] | None:
        """Centre ``(x, y)`` and side (px) of the second-pass crop for a first-pass result; None
        when the first pass found nothing."""
        box = head_box(first)
        if box is None:
            return None
        side = max(box[2] - box[0], box[3] - box[1]) * self.zoom_margin
        return ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2), side

    def _segment(self, color: np.ndarray, *, probs: bool = False):
        """One pass at ``conf``, fused with the mirrored image's pass when ``flip_tta``; with
        ``probs`` also ``{cls: (H, W) float32}``, the mask probabilities of each class's best
        detection over the whole image (0 outside its box; flip-fused as its mask is)."""
        if not self.flip_tta:
            if not probs:
                return self._predict_once(color)
            res, soft = self._predict_once(color, soft=True)
            return res, _prob_maps(soft, color.shape[:2], set(res.classes.tolist()))
        low = min(self.conf, self.zoom_conf)  # a class one run finds weakly still adds its score
        res, soft = self._predict_once(color, conf=low, soft=True)
        _, soft_m = self._predict_once(np.ascontiguousarray(color[:, ::-1]), conf=low, soft=True)
        if not probs:
            return _above(_fuse_mirrored(res, soft, soft_m), self.conf)
        fused, maps = _fuse_mirrored(res, soft, soft_m, probs=True)
        out = _above(fused, self.conf)
        kept = set(out.classes.tolist())
        return out, {c: m for c, m in maps.items() if c in kept}

    def _predict_once(self, color: np.ndarray, conf: float | None = None, *, soft: bool = False):
        """One pass; with ``soft`` also the best detection's mask probabilities per dataset class,
        ``{cls: (box (4,), score, row0, col0, (h_box, w_box) float32, threshold)}`` (only detections
        whose mask is not empty, so each is its class's first detection in the result)."""
        h0, w0 = color.shape[:2]
        img, ratio, pad = letterbox(color, (self.imgsz, self.imgsz), auto=self.auto, stride=32)
        x = torch.from_numpy(np.ascontiguousarray(img)).to(self.device).permute(2, 0, 1)[None].float() / 255.0
        preds, proto = self._forward(x)
        nc = preds.shape[1] - 4 - proto.shape[1]
        conf = self.conf if conf is None else conf
        det = non_max_suppression(preds.float(), conf=conf, iou=self.iou, max_det=self.max_det, nc=nc)[0]
        mapping = self.classes if self.classes is not None else list(range(nc))
        if len(mapping) != nc:
            raise ModelError(f"classes: the model has {nc} output classes, got a mapping of {len(mapping)}")
        n = det.shape[0]
        best_soft: dict[int, tuple] = {}
        if n:
            boxes = scale_boxes(det[:, :4].double(), ratio, pad, (h0, w0))
            det_cls = [mapping[int(c)] for c in det[:, 5].tolist()]
            thr = np.array([self.mask_threshold[c] if c < self.num_classes else 0.5 for c in det_cls])
            firsts = sorted({det_cls.index(c) for c in set(det_cls)}) if soft else []
            p = proto[0].float()
            logits = (det[:, 6:].float() @ p.reshape(p.shape[0], -1)).reshape(n, *p.shape[1:])  # [N, h/4, w/4]
            refine = {}
            if self.refine_classes:  # default radius: half a prototype cell in original pixels
                cell_px = 4.0 / min(ratio)
                radius = self.refine_radius_px or max(1, round(cell_px / 2))
                which = np.array([mapping[int(c)] in self.refine_classes for c in det[:, 5].tolist()])
                refine = {"guide": color, "refine": which, "radius_px": int(radius), "eps": self.refine_eps}
            inst_np = masks_in_boxes(logits, boxes, ratio, pad, (h0, w0), thresholds=thr, soft=firsts, **refine)
            if soft:
                inst_np, probs = inst_np  # [N, H, W] bool, {k: (r0, c0, prob)}
            keep = inst_np.reshape(n, -1).any(1)
            if soft:
                b = boxes.cpu().numpy().astype(np.float64)
                best_soft = {det_cls[k]: (b[k], float(det[k, 4]), *probs[k], float(thr[k])) for k in probs if keep[k]}
            inst_np = inst_np[keep]
            keep_t = torch.from_numpy(keep).to(det.device)
            boxes_np = boxes[keep_t].cpu().numpy().astype(np.float64)
            det = det[keep_t]
            scores_np = det[:, 4].double().cpu().numpy()
            cls_np = np.array([mapping[int(c)] for c in det[:, 5].tolist()], dtype=np.int64)
        else:
            boxes_np = np.zeros((0, 4))
            scores_np = np.zeros(0)
            cls_np = np.zeros(0, dtype=np.int64)
            inst_np = np.zeros((0, h0, w0), dtype=bool)
        res = _result(inst_np, boxes_np, scores_np, cls_np, self.num_classes, self.merge)
        return (res, best_soft) if soft else res


def _rgb(color) -> np.ndarray:
    """``color`` as an array, checked to be (H, W, 3) uint8 RGB."""
    color = np.asarray(color)
    if color.ndim != 3 or color.shape[2] != 3 or color.dtype != np.uint8:
        raise ValidationError(f"color: expected (H, W, 3) uint8 RGB, got {color.shape} {color.dtype}")
    return color


def _prob_maps(soft: dict, shape: tuple[int, int], classes: set[int]) -> dict[int, np.ndarray]:
    """``{cls: (H, W) float32}`` mask probabilities from :meth:`Predictor._predict_once`'s ``soft``
    entries (0 outside the box), for the classes in ``classes``."""
    maps = {}
    for cls, (_, _, r0, c0, prob, _) in soft.items():
        if cls in classes:
            m = np.zeros(shape, np.float32)
            m[r0:r0 + prob.shape[0], c0:c0 + prob.shape[1]] = prob
            maps[cls] = m
    return maps


def _fuse_mirrored(res: SegResult, soft: dict, soft_m: dict, *, probs: bool = False):
    """Flip test-time augmentation: fuse each class's best detection with the mirrored run's.

    ``res`` / ``soft`` come from the image, ``soft_m`` from the image mirrored left-right
    (``soft``: see :meth:`Predictor._predict_once`). Per class found by either run, the fused detection
    has the mean mask probability of the runs that found it (mirrored back), thresholded at the class's
    mask threshold, the mean box of those runs and the mean score of both runs (0 for a miss); it
    replaces the class's best detection, the other detections of ``res`` are kept. A fused detection
    whose mask is empty is dropped. With ``probs`` also ``{cls: (H, W) float32}``, the fused
    probabilities of every class found.
    """
    h0, w0 = res.masks.shape[1:]
    inst, boxes, scores, classes = [], [], [], []
    maps: dict[int, np.ndarray] = {}
    for cls in sorted(set(soft) | set(soft_m)):
        acc = np.zeros((h0, w0), np.float32)
        runs, bxs, sc = 0, [], 0.0
        for entry, mirrored in ((soft.get(cls), False), (soft_m.get(cls), True)):
            if entry is None:
                continue
            box, score, r0, c0, prob, thr = entry
            h, w = prob.shape
            if mirrored:
                prob, c0 = prob[:, ::-1], w0 - c0 - w
                box = np.array([w0 - box[2], box[1], w0 - box[0], box[3]])
            acc[r0:r0 + h, c0:c0 + w] += prob
            runs += 1
            bxs.append(box)
            sc += score
        score = sc / 2.0
        mask = acc > thr * runs
        if probs:
            maps[cls] = acc / runs
        if mask.any():
            inst.append(mask)
            boxes.append(np.mean(bxs, axis=0))
            scores.append(score)
            classes.append(cls)
    for k in range(len(res.scores)):  # the other detections of the unmirrored run
        c = int(res.classes[k])
        if c not in soft or k != int(np.flatnonzero(res.classes == c)[0]):
            inst.append(res.instance_masks[k])
            boxes.append(res.boxes[k])
            scores.append(res.scores[k])
            classes.append(c)
    if not scores:
        out = _result(np.zeros((0, h0, w0), bool), np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64),
                      res.masks.shape[0], res.merge)
    else:
        order = np.argsort(-np.asarray(scores), kind="stable")
        out = _result(np.stack(inst)[order], np.asarray(boxes, np.float64)[order], np.asarray(scores)[order],
                      np.asarray(classes, np.int64)[order], res.masks.shape[0], res.merge)
    return (out, maps) if probs else out


def _result(inst: np.ndarray, boxes: np.ndarray, scores: np.ndarray, classes: np.ndarray, num_classes: int,
            merge: str) -> SegResult:
    """A SegResult from detections sorted by score, with the per-class masks made by ``merge``."""
    h0, w0 = inst.shape[1:]
    masks = np.zeros((num_classes, h0, w0), dtype=bool)
    for cls in range(num_classes):
        idx = np.nonzero(classes == cls)[0]
        if len(idx) == 0:
            continue
        masks[cls] = inst[idx[0]] if merge == "best" else inst[idx].any(0)
    return SegResult(masks, boxes, scores, classes, inst, merge)


def _above(res: SegResult, conf: float) -> SegResult:
    """The detections of ``res`` scoring above ``conf`` (class masks rebuilt from them)."""
    keep = res.scores > conf  # as NMS compares
    if keep.all():
        return res
    return _result(res.instance_masks[keep], res.boxes[keep], res.scores[keep], res.classes[keep],
                   res.masks.shape[0], res.merge)


def head_box(result: SegResult, *, grow: float = 0.25) -> np.ndarray | None:
    """Box of the head in a first-pass result: the top detection joined with the best detection of
    each other class whose box meets it (grown by ``grow`` of its size on each side).

    Returns
    -------
    (4,) float64 xyxy in image pixels, or None when there is no detection.
    """
    if len(result.scores) == 0:
        return None
    top = result.boxes[0].copy()
    w, h = top[2] - top[0], top[3] - top[1]
    near = top + np.array([-w, -h, w, h]) * grow
    out = top.copy()
    for cls in np.unique(result.classes):
        i = int(np.flatnonzero(result.classes == cls)[0])  # detections are sorted by score
        b = result.boxes[i]
        if b[0] < near[2] and b[2] > near[0] and b[1] < near[3] and b[3] > near[1]:
            out = np.array([min(out[0], b[0]), min(out[1], b[1]), max(out[2], b[2]), max(out[3], b[3])])
    return out


def _paste(res: SegResult, origin: tuple[int, int], shape: tuple[int, int]) -> SegResult:
    """A result computed on a crop whose top-left pixel is image pixel ``origin``, moved into an
    image of ``shape`` (H, W): masks cut to the image, boxes shifted and clipped; detections left
    with an empty mask are dropped."""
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


def _meta_get(meta: dict, key: str):
    if key in meta:
        return meta[key]
    for sub in ("config", "train_config", "cfg"):
        inner = meta.get(sub)
        if isinstance(inner, dict) and key in inner:
            return inner[key]
    return None


def load_predictor(
    weights: str | os.PathLike[str] | None = None,
    *,
    device: str = "cpu",
    imgsz: int | None = None,
    conf: float = 0.25,
    iou: float = 0.7,
    merge: str = "best",
    refine_classes: Sequence[int] = (),
    zoom: bool | None = None,
    zoom_conf: float = 0.05,
    flip_tta: bool = DEFAULT_FLIP_TTA,
    mask_threshold: float | Sequence[float] = DEFAULT_MASK_THRESHOLD,
    refiner="auto",
) -> Predictor:
    """Load trained weights into a :class:`Predictor`.

    Parameters
    ----------
    weights : path, optional
        Weights file written by the trainer; default :data:`DEFAULT_WEIGHTS` (the shipped weights).
    device : str
        Torch device.
    imgsz : int, optional
        Letterbox size; default the training image size stored in the weights (else 640).
    conf, iou : float
        Detection confidence and NMS IoU thresholds.
    merge : {"best", "union"}
        Per-class mask rule (see :class:`Predictor`).
    refine_classes : sequence of int
        Classes refined with the guided filter (experimental, see :class:`Predictor`).
    zoom : bool, optional
        Two-pass prediction (see :class:`Predictor`); default: on when the weights were trained with
        zoom crops (``zoom > 0`` in their training config).
    zoom_conf : float
        First-pass threshold that places the zoom crop (see :class:`Predictor`).
    flip_tta : bool
        Test-time flip (see :class:`Predictor`); default :data:`DEFAULT_FLIP_TTA`.
    mask_threshold : float or sequence of float
        Mask probability threshold, one or one per class (see :class:`Predictor`); default
        :data:`DEFAULT_MASK_THRESHOLD`.
    refiner : "auto", path, EdgeRefiner or None
        Second-stage disc-edge refiner (:mod:`sunkit.seg.refine`) or its weights file. ``"auto"``
        (default): :data:`DEFAULT_REFINER` when that file exists and was trained on these weights
        (same SHA-256), else none. None: no refiner.

    Returns
    -------
    Predictor

    Raises
    ------
    ModelError
        The weights file does not exist or cannot be loaded.
    """
    path = Path(DEFAULT_WEIGHTS if weights is None else weights)
    if not path.is_file():
        raise ModelError(
            f"{path}: segmentation weights not found; pass weights=... (--weights FILE), "
            "or train a model with `sunkit train` and pass its best.pt"
        )
    from sunkit.seg.weights import load_weights

    model, meta = load_weights(path)
    if hasattr(model, "fuse"):
        model.fuse()  # BatchNorm folded into the convolutions: same eval outputs, faster
    meta = dict(meta or {})
    size = imgsz if imgsz is not None else _meta_get(meta, "imgsz")
    classes = _meta_get(meta, "classes")
    if zoom is None:
        zoom = float(_meta_get(meta, "zoom") or 0.0) > 0
    logger.info("loaded %s (imgsz %s, classes %s, zoom %s)", path, size, classes, zoom)
    if isinstance(refiner, str) and refiner == "auto":
        refiner = _matching_default_refiner(path, device) if zoom else None
    elif refiner is not None and not isinstance(refiner, torch.nn.Module):
        from sunkit.seg.refine import load_refiner

        refiner = load_refiner(refiner, device=device)
    return Predictor(
        model,
        device=device,
        imgsz=int(size) if size else 640,
        conf=conf,
        iou=iou,
        classes=classes,
        merge=merge,
        refine_classes=refine_classes,
        zoom=zoom,
        zoom_conf=zoom_conf,
        flip_tta=flip_tta,
        mask_threshold=mask_threshold,
        refiner=refiner,
    )


def _matching_default_refiner(weights: Path, device: str):
    """:data:`DEFAULT_REFINER` loaded, when it exists and records ``weights``'s SHA-256; else None."""
    if not DEFAULT_REFINER.is_file():
        return None
    from sunkit.provenance import hash_file
    from sunkit.seg.refine import load_refiner

    ref = load_refiner(DEFAULT_REFINER, device=device)
    if ref.meta.get("weights_sha256") != hash_file(weights):
        logger.info("%s: not trained on %s; no refiner", DEFAULT_REFINER, weights)
        return None
    return ref


def _label_names(df) -> list[str]:
    """One unique label file name per row: the colour file's stem, made unique with the row number."""
    stems = [Path(c).stem for c in df["color"]]
    counts: dict[str, int] = {}
    for s in stems:
        counts[s] = counts.get(s, 0) + 1
    return [f"{s}.txt" if counts[s] == 1 else f"{s}_row{r}.txt" for s, r in zip(stems, df["row"], strict=True)]


def segment_samples(
    samples_csv: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    weights: str | os.PathLike[str] | None = None,
    conf: float = 0.25,
    imgsz: int | None = None,
    progress: bool = True,
    device: str = "cpu",
    merge: str = "best",
    predictor: Predictor | None = None,
    zoom: bool | None = None,
    flip_tta: bool = DEFAULT_FLIP_TTA,
    mask_threshold: float | Sequence[float] = DEFAULT_MASK_THRESHOLD,
    refiner="auto",
) -> Path:
    """Segment every capture of a manifest and write YOLO-seg predictions (``sunkit segment``).

    Writes one label file per capture into ``out_dir`` (``class x1 y1 ... conf`` per fragment of each
    class mask, see :meth:`SegResult.to_label_instances`), ``out_dir/samples.csv`` (the input manifest
    with its ``labels`` column pointing at the predictions, all paths relative to ``out_dir``, plus a
    ``segment_error`` column: '' or why the row has no prediction) and ``out_dir/provenance.json``.

    Parameters
    ----------
    samples_csv : path
        Input manifest (data contract).
    out_dir : path
        Output folder (created); must not be the manifest's own folder.
    weights : path, optional
        Weights file; default the shipped weights.
    conf : float
        Detection confidence threshold.
    imgsz : int, optional
        Letterbox size; default from the weights.
    progress : bool
        Show a progress bar.
    device : str
        Torch device.
    merge : {"best", "union"}
        Per-class mask rule.
    predictor : Predictor, optional
        Use this predictor instead of loading ``weights`` (``weights`` is then only recorded).
    zoom : bool, optional
        Two-pass prediction (:class:`Predictor`); default as the weights were trained.
    flip_tta, mask_threshold
        Test-time flip and mask probability thresholds (:class:`Predictor`).
    refiner : "auto", path, EdgeRefiner or None
        Second-stage disc-edge refiner (:func:`load_predictor`); default the shipped one when it
        matches the weights.

    Returns
    -------
    pathlib.Path
        ``out_dir/samples.csv``.

    Raises
    ------
    DataFileError, ManifestError
        The manifest is missing or unusable as a whole.
    ModelError
        The weights cannot be loaded.
    """
    from tqdm.auto import tqdm

    from sunkit.provenance import now_utc, write_provenance

    started = now_utc()
    samples_csv = Path(samples_csv)
    out = Path(out_dir)
    df = read_samples(samples_csv, strict=False)
    if out.resolve() == samples_csv.resolve().parent:
        raise ValidationError(f"{out}: out_dir must differ from the manifest's folder (it would overwrite {samples_csv.name})")
    weights_used = None if weights is None else Path(weights)  # recorded in the provenance
    if predictor is None:
        weights_used = Path(DEFAULT_WEIGHTS if weights is None else weights)
        predictor = load_predictor(weights_used, device=device, imgsz=imgsz, conf=conf, merge=merge, zoom=zoom,
                                   flip_tta=flip_tta, mask_threshold=mask_threshold, refiner=refiner)
    out.mkdir(parents=True, exist_ok=True)
    names = _label_names(df)
    labels_col: list[str] = []
    errors: list[str] = []
    n_found = 0
    for i, r in enumerate(tqdm(list(df.itertuples(index=False)), desc="segment", disable=not progress)):
        err = str(getattr(r, "row_error", "") or "")
        if not err:
            try:
                result = predictor.predict(read_color(r.color))
            except (DataFileError, CaptureError) as e:
                err = str(e)
        if err:
            logger.warning("row %s: no prediction (%s)", r.row, err)
            labels_col.append("")
            errors.append(err)
            continue
        label_path = out / names[i]
        instances = result.to_label_instances()
        write_labels(label_path, instances)
        n_found += bool(instances)
        labels_col.append(str(label_path.resolve()))
        errors.append("")
    df = df.copy()
    df["labels"] = labels_col
    df["segment_error"] = errors
    csv_path = out / "samples.csv"
    _write_samples(df.drop(columns=["row_error"], errors="ignore"), csv_path)
    try:
        write_provenance(
            out,
            inputs={"manifest": samples_csv},
            parameters={
                "conf": predictor.conf,
                "iou": predictor.iou,
                "imgsz": predictor.imgsz,
                "merge": predictor.merge,
                "zoom": predictor.zoom,
                "zoom_conf": predictor.zoom_conf,
                "flip_tta": predictor.flip_tta,
                "mask_threshold": list(predictor.mask_threshold),
                "refiner": None if predictor.refiner is None else (predictor.refiner.source or "in memory"),
                "device": str(predictor.device),
            },
            weights=weights_used,
            started_at=started,
            finished_at=now_utc(),
            extra={"captures": len(df), "with_detections": n_found, "failed": sum(bool(e) for e in errors)},
        )
    except (OSError, SunkitError) as e:  # provenance is a record, not the result
        logger.warning("%s: could not write provenance (%s)", out, e)
    return csv_path
