"""Segmentation inference: a :class:`Predictor` around a trained model, and :func:`load_predictor`.

Pipeline of :meth:`Predictor.predict` (masks at the original resolution, as ``retina_masks=True``):

1. letterbox the RGB image to ``imgsz`` (aspect kept, grey padding; ``auto`` pads only to a multiple of 32);
2. forward pass in eval mode: ``preds [1, 4+nc+32, A]`` and ``proto [1, 32, h/4, w/4]``;
3. NMS: confidence ``conf`` (0.25), best class per box, class-aware, IoU 0.7, at most 300 detections;
4. boxes mapped back to the original image (padding removed, divided by the gain, clipped);
5. mask logits ``coeffs · proto`` resampled **at the original image resolution**
   (:mod:`sunkit.seg.masks`), cropped by the box (pixel centre inside) and thresholded at the class's
   mask probability threshold. Detections whose mask is empty are dropped.

Two-pass ("zoom") prediction, for weights trained with zoom crops
(:attr:`sunkit.seg.augment.AugmentConfig.zoom`): the pass above finds the head in the whole image;
a square crop around it (side ``zoom_margin`` x the long side of the head box, cut by
:func:`sunkit.seg.letterbox.crop_square`) is segmented by a second pass, and its masks and boxes are
placed back into the original image. At 320 px a whole 640x480 image leaves a 10 mm rim at 1 m about
0.75 prototype cells high; the crop magnifies the head about 3.5x, so the thin rim survives. The
first pass places the crop from detections down to ``zoom_conf`` (0.05): a small or distant head is
often found only weakly in the whole image and confidently in the crop. When the crop yields
nothing, the first pass's detections above ``conf`` are returned.

Test-time flip (``flip_tta``, :mod:`sunkit.seg.tta`) and mask thresholds (``mask_threshold``): the
(second-pass) image is also segmented mirrored left-right and each class's best detection is fused
with its mirror image (mask probabilities averaged, then thresholded per class). The deployed
defaults (flip on, edge threshold 0.6) were chosen on held-out scenes (``benchmarks/segmentation.md``).

Edge refiner (:mod:`sunkit.seg.refine`; a sunkit addition): after the second pass, a small U-Net
looks at the zoom crop and the model's mask probabilities and replaces the mask of the best
disc-edge detection by its own. :func:`load_predictor` uses :data:`sunkit.seg.weights.DEFAULT_REFINER`
by default only with the weights it was trained on. :meth:`Predictor.predict_crop` returns the second
pass with its probabilities, the refiner's training data.

Class masks: :attr:`SegResult.masks` holds one mask per class. With ``merge="best"`` (default) it is
the mask of the class's highest-confidence detection: the model is trained with all fragments of a
class in a capture as ONE instance, so a second detection of the same class is a duplicate or a false
positive (another head in the background), and keeping it would move the measured disc. With
``merge="union"`` it is the union of every detection of that class above ``conf``.

torch: everything after the forward (NMS, masks, flip fusion) is numpy, and so is the forward under
ONNX Runtime: with ``backend="onnx"`` and the export cached, :func:`load_predictor` never imports
torch (:func:`sunkit.seg.onnx_backend.cached_onnx_model`), which keeps a run's start-up short.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sunkit.errors import ModelError, ValidationError
from sunkit.seg.depth_channel import pad_values, with_depth
from sunkit.seg.letterbox import crop_square, letterbox, scale_boxes
from sunkit.seg.masks import inside_crop, paste_result, soft_masks_in_boxes
from sunkit.seg.model_files import load_model_file, matching_default_refiner
from sunkit.seg.nms import non_max_suppression
from sunkit.seg.predict_config import PredictConfig
from sunkit.seg.result import CropPrediction, Refiner, SegResult, SoftMask, SoftPass, SoftResult
from sunkit.seg.threads import default_intra_op_threads, intra_op_threads
from sunkit.seg.tta import fuse_crops, fuse_mirrored, place_probabilities
from sunkit.seg.weights import DEFAULT_EDGE_WEIGHTS, DEFAULT_REFINER, DEFAULT_WEIGHTS

__all__ = ["EDGE_CLASS", "Predictor", "default_intra_op_threads", "intra_op_threads", "load_predictor"]

logger = logging.getLogger(__name__)

#: Dataset class of the disc edge (the single class of an edge model).
EDGE_CLASS = 1

class Predictor:
    """Runs a segmentation model on RGB images and returns masks at the original resolution.

    Parameters
    ----------
    model : torch.nn.Module or OnnxSegModel
        Eval-mode forward ``[B, 3, h, w] -> (preds [B, 4+nc+32, A], proto [B, 32, h/4, w/4])``: the torch
        model (tensors in and out, run under ``torch.inference_mode``), or any object with
        ``takes_numpy = True`` called with a float32 array and returning two arrays, such as its ONNX
        Runtime session (:class:`sunkit.seg.onnx_backend.OnnxSegModel`). The image and its mirror
        image of the test-time flip go through it as one batch of two.
    config : PredictConfig, optional
        Settings; default :class:`PredictConfig` (an unset ``imgsz`` is 640, an unset ``zoom`` off).
    device : str
        Torch device.
    refiner : Refiner, optional
        Second-stage mask refiner applied to the zoom crop (:mod:`sunkit.seg.refine`); needs zoom.
        ``config.refiner`` is not read here (:func:`load_predictor` resolves it).
    edge : Predictor, optional
        A single-task disc-edge predictor (one-pass, its classes ``(1,)``) that segments the zoom crop;
        its disc-edge detections replace this model's (:meth:`predict`). Needs zoom.
        ``config.edge_weights`` is not read here (:func:`load_predictor` resolves it).
    in_channels : {3, 4}
        The model's input channels: 4 for an RGB + depth model (:mod:`sunkit.seg.depth_channel`),
        which then needs the capture's depth (:meth:`predict` ``depth_mm``); supported as the edge
        model or a one-pass predictor.

    Attributes
    ----------
    config : PredictConfig
        The settings in use: ``imgsz`` and ``zoom`` resolved, ``refiner`` naming the refiner's file
        (``"in memory"`` without one) or None.
    """

    def __init__(self, model: Any, config: PredictConfig | None = None, *, device: str = "cpu",
                 refiner: Refiner | None = None, edge: Predictor | None = None, in_channels: int = 3) -> None:
        config = PredictConfig() if config is None else config
        if in_channels not in (3, 4):
            raise ValidationError(f"in_channels: expected 3 (RGB) or 4 (RGB + depth), got {in_channels!r}")
        if in_channels == 4 and config.zoom:
            raise ValidationError("in_channels: a four-channel (RGB + depth) model runs as the edge model or "
                                  "one-pass (zoom=False), not as a zooming main model")
        if refiner is not None and not config.zoom:
            raise ValidationError("refiner: works on the zoom crop; it needs zoom=True")
        if edge is not None and not config.zoom:
            raise ValidationError("edge: the edge model segments the zoom crop; it needs zoom=True")
        if edge is not None and edge.config.classes != (EDGE_CLASS,):
            raise ValidationError(f"edge: expected a single-task disc-edge model (classes ({EDGE_CLASS},)), "
                                  f"got classes {edge.config.classes}")
        edge_source = None
        if edge is not None:
            edge_source = config.edge_weights if config.edge_weights not in (None, "auto") else "in memory"
        self.config = config.replace(
            imgsz=640 if config.imgsz is None else config.imgsz,
            zoom=bool(config.zoom),
            refiner=None if refiner is None else (refiner.source or "in memory"),
            edge_weights=edge_source,
        )
        self.device = str(device)
        self.model = model.to(self.device).eval()
        self.refiner = refiner
        self.edge = edge
        self.in_channels = int(in_channels)

    @property
    def needs_depth(self) -> bool:
        """Whether :meth:`predict` needs the capture's depth (a four-channel model or edge model)."""
        return self.in_channels == 4 or (self.edge is not None and self.edge.in_channels == 4)

    def _forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``preds [B, 4+nc+32, A]`` and ``proto [B, 32, h/4, w/4]`` (float32 arrays) of the letterboxed
        batch ``x`` ``[B, 3, h, w]`` (float32 in [0, 1])."""
        if getattr(self.model, "takes_numpy", False):
            out = self.model(x)
        else:
            from sunkit.seg.torch_forward import torch_forward  # torch: only for a torch model

            out = torch_forward(self.model, x, self.device)
        if not (isinstance(out, tuple | list) and len(out) == 2 and out[0].ndim == 3 and out[1].ndim == 4
                and out[0].shape[0] == out[1].shape[0] == x.shape[0]):
            raise ModelError("model: eval-mode forward must return (preds [B, 4+nc+32, A], proto [B, 32, h, w])")
        return np.asarray(out[0], dtype=np.float32), np.asarray(out[1], dtype=np.float32)

    def predict(self, color: np.ndarray, *, view: str | None = None,
                choose: Callable[[SegResult], int | None] | None = None,
                depth_mm: np.ndarray | None = None, variants: list[SegResult] | None = None) -> SegResult:
        """Segment one RGB image.

        Parameters
        ----------
        color : (H, W, 3) uint8
            RGB image.
        view : {"front", "side"} or None, keyword-only
            The capture's view. With an edge model (:attr:`edge`), the disc edge of every view but a
            front view comes from it (the edge model is trained on side views; a front view's
            measurement reads the disc surface only).
        choose : callable, keyword-only
            ``first-pass result -> detection index`` of the head to zoom on (the target among several
            heads, e.g. :func:`sunkit.seg.target.choose_head` with the capture's depth), or the head's
            ``(4,)`` box (xyxy px, :meth:`sunkit.seg.target.HeadChoice.zoom_box`); None or a None
            index: the top detection. Only with zoom.
        depth_mm : (H, W) float, keyword-only
            The capture's depth in mm (0 = none), aligned with ``color``; needed only when
            :attr:`needs_depth` (and then cut with the zoom crop for the edge model).
        variants : list, keyword-only
            With an edge model and ``edge_crop_fusion="median"``: receives, per further crop of
            ``edge_crop_scales``, the returned result with that crop's disc edge in place of the
            zoom crop's (image pixels); with ``zoom_margin_variants``, in any view but a front view,
            the result of each further margin's zoom crop that detects anything (a whole second
            pass: disc surface and disc edge); left empty otherwise.

        Returns
        -------
        SegResult
            Masks, boxes and scores in original image pixels.
        """
        cfg = self.config
        color = _rgb(color)
        if self.needs_depth:
            if depth_mm is None:
                raise ValidationError("depth_mm: this predictor's model reads depth (an RGB + depth model); "
                                      "pass the capture's depth in mm")
            depth_mm = np.asarray(depth_mm)
            if depth_mm.shape != color.shape[:2]:
                raise ValidationError(f"depth_mm: {depth_mm.shape} does not match the colour image's {color.shape[:2]}")
        if not cfg.zoom:
            return self._segment(color if self.in_channels == 3 else with_depth(color, depth_mm))
        first = self._run(color, conf=min(cfg.zoom_conf, cfg.conf)).result
        chosen = None if choose is None else choose(first)
        if isinstance(chosen, np.ndarray):
            window = self.zoom_window(first, box=chosen)
        else:
            window = self.zoom_window(first, index=chosen)
        if window is not None:
            second, further = self._zoom_pass(color, window, depth_mm, view)
            if len(second.scores):
                if variants is not None:
                    variants.extend(second.with_classes_from(paste_result(e, o, color.shape[:2]), (EDGE_CLASS,))
                                    for e, o in further)
                    if view != "front":  # the further zoom margins, each a whole zoom pass
                        centre, side = window
                        for m in cfg.zoom_margin_variants:
                            other = self._zoom_pass(color, (centre, side * m / cfg.zoom_margin), depth_mm, view)[0]
                            variants.extend([other] if len(other.scores) else [])
                return second
        return first.above(cfg.conf)

    def _zoom_pass(self, color: np.ndarray, window: tuple[tuple[float, float], float], depth_mm: np.ndarray | None,
                   view: str | None) -> tuple[SegResult, list[tuple[SegResult, tuple[int, int]]]]:
        """The second pass on the zoom crop ``window`` (centre, side; px), in image pixels: the main model
        (and refiner) with the edge model's disc edge in every view but a front view; and the further
        edge crops' own results (:meth:`_edge_pass`, crop pixels and origin)."""
        crop, origin = crop_square(color, *window)
        edge_view = self.edge is not None and view != "front"
        soft = None
        if self.refiner is None and not (edge_view and self.config.edge_with_main):
            res = self._segment(crop)
        else:
            soft = self._segment_soft(crop)
            res = soft.result if self.refiner is None else self.refiner.apply(crop, soft.result, soft.probs)
        further = []
        if edge_view:
            edge_res, further = self._edge_pass(color, window, depth_mm, (crop, origin),
                                                soft if self.config.edge_with_main else None)
            res = res.with_classes_from(edge_res, (EDGE_CLASS,))
        return paste_result(res, origin, color.shape[:2]), further

    def predict_crop(self, color: np.ndarray) -> CropPrediction | None:
        """The zoom pass of :meth:`predict` on ``color`` ((H, W, 3) uint8 RGB) before any refiner, with
        its mask probabilities; None when the predictor does not zoom or the first pass finds no head."""
        cfg = self.config
        color = _rgb(color)
        if not cfg.zoom:
            return None
        window = self.zoom_window(self._run(color, conf=min(cfg.zoom_conf, cfg.conf)).result)
        if window is None:
            return None
        crop, origin = crop_square(color, *window)
        soft = self._segment_soft(crop)
        return CropPrediction(crop, origin, soft.result, soft.probs)

    def centre_look_pass(self, color: np.ndarray) -> SegResult:
        """The first pass over the image's middle at twice its scale (``PredictConfig.centre_look``,
        :func:`sunkit.seg.target.choose_target`): a square crop of half the image's long side around
        its centre; the detections no crop border cuts, in image pixels.

        Parameters
        ----------
        color : (H, W, 3) uint8
            RGB image.

        Returns
        -------
        SegResult
            Detections down to ``min(zoom_conf, conf)``, boxes and masks in image pixels.
        """
        color = _rgb(color)
        h, w = color.shape[:2]
        crop, origin = crop_square(color, (w / 2, h / 2), max(h, w) / 2)
        res = self._run(crop, conf=min(self.config.zoom_conf, self.config.conf)).result
        return paste_result(res.subset(inside_crop(res.boxes, crop.shape[0], origin, (h, w))), origin, (h, w))

    def zoom_window(self, first: SegResult, *, index: int | None = None,
                    box: np.ndarray | None = None) -> tuple[tuple[float, float], float] | None:
        """Centre ``(x, y)`` and side (px) of the second-pass crop for a first-pass result (around its
        detection ``index``, default the top one, or around ``box``, xyxy px); None when the first
        pass found nothing."""
        box = first.head_box(index=index) if box is None else np.asarray(box, dtype=np.float64)
        if box is None:
            return None
        side = max(box[2] - box[0], box[3] - box[1]) * self.config.zoom_margin
        return ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2), side

    def _edge_pass(self, color: np.ndarray, window: tuple[tuple[float, float], float], depth_mm: np.ndarray | None,
                   zoom_crop: tuple[np.ndarray, tuple[int, int]], main: SoftResult | None = None,
                   ) -> tuple[SegResult, list[tuple[SegResult, tuple[int, int]]]]:
        """The edge model's detections on the zoom crop ``window`` (centre, side; ``zoom_crop`` its
        colour and origin, already cut; in the crop's pixels), over the crops of ``edge_crop_scales`` fused
        (:func:`sunkit.seg.tta.fuse_crops`), and, with ``edge_crop_fusion="median"``, the further
        crops' own (crop pixels, origin). With ``main`` (the main model's zoom pass with its
        probabilities, ``edge_with_main``), the two models' best bands averaged over the one crop."""
        cfg, edge = self.config, self.edge
        centre, side = window
        crops, origins = [], []
        for scale in cfg.edge_crop_scales:
            crop, origin = zoom_crop if scale == 1.0 else crop_square(color, centre, side * scale)
            if edge.in_channels == 4:
                crop = with_depth(crop, crop_square(depth_mm, centre, side * scale, color=0)[0])
            crops.append(crop)
            origins.append(origin)
        base = cfg.edge_crop_scales.index(1.0)
        if main is not None:  # one crop (the config's check): the two models' bands averaged
            fused = fuse_crops([edge._segment_soft(crops[base]), main], [origins[base]] * 2, 0, EDGE_CLASS,
                               edge.config.mask_threshold[EDGE_CLASS])
            return fused.above(edge.config.conf), []
        if len(crops) == 1 or cfg.edge_crop_fusion == "median":
            own = edge._segment(crops[base])
            if len(crops) == 1:
                return own, []
            others = [k for k in range(len(crops)) if k != base]
            softs = edge._segment_soft_many([crops[k] for k in others], [cfg.edge_crop_flip] * len(others))
            return own, [(sr.result.above(edge.config.conf), origins[k]) for sr, k in zip(softs, others, strict=True)]
        flips = [cfg.edge_crop_flip or k == base for k in range(len(crops))]
        fused = fuse_crops(edge._segment_soft_many(crops, flips), origins, base, EDGE_CLASS,
                           edge.config.mask_threshold[EDGE_CLASS])
        return fused.above(edge.config.conf), []

    def _segment_soft_many(self, colors: list[np.ndarray], flips: list[bool]) -> list[SoftResult]:
        """Several images down to ``min(conf, zoom_conf)``, each fused with its mirror image
        (:meth:`_flip_fused`) where ``flips`` says so and this config's ``flip_tta`` is on, else one
        pass with probabilities; sent through the model as one batch."""
        low = min(self.config.conf, self.config.zoom_conf)
        mirror = [bool(f) and self.config.flip_tta for f in flips]
        images = [x for c, m in zip(colors, mirror, strict=True)
                  for x in ((c, np.ascontiguousarray(c[:, ::-1])) if m else (c,))]
        runs = iter(self._runs(images, conf=low, with_probs=True))
        out = []
        for c, m in zip(colors, mirror, strict=True):
            one = next(runs)
            if m:
                out.append(fuse_mirrored(one.result, one.best, next(runs).best))
            else:
                out.append(SoftResult(one.result, place_probabilities(one.best, c.shape[:2],
                                                                      set(one.result.classes.tolist()))))
        return out

    def _segment(self, color: np.ndarray) -> SegResult:
        """One pass at ``conf``, fused with the mirrored image's pass when ``flip_tta``."""
        if not self.config.flip_tta:
            return self._run(color).result
        return self._flip_fused(color).result.above(self.config.conf)

    def _segment_soft(self, color: np.ndarray) -> SoftResult:
        """:meth:`_segment` with the mask probabilities of each class's best detection over the whole
        image (0 outside its box; flip-fused as its mask is)."""
        if not self.config.flip_tta:
            one = self._run(color, with_probs=True)
            return SoftResult(one.result, place_probabilities(one.best, color.shape[:2], set(one.result.classes.tolist())))
        fused = self._flip_fused(color)
        out = fused.result.above(self.config.conf)
        kept = set(out.classes.tolist())
        return SoftResult(out, {c: m for c, m in fused.probs.items() if c in kept})

    def _flip_fused(self, color: np.ndarray) -> SoftResult:
        """The image's pass fused with its mirror image's, both down to ``min(conf, zoom_conf)``."""
        low = min(self.config.conf, self.config.zoom_conf)  # a class one run finds weakly still adds its score
        one, mirrored = self._runs([color, np.ascontiguousarray(color[:, ::-1])], conf=low, with_probs=True)
        return fuse_mirrored(one.result, one.best, mirrored.best)

    def _run(self, color: np.ndarray, conf: float | None = None, *, with_probs: bool = False) -> SoftPass:
        """One pass of the model at ``conf`` (default the config's); with ``with_probs`` the best
        detection of each class keeps its mask probabilities (:attr:`SoftPass.best`, else empty)."""
        return self._runs([color], conf, with_probs=with_probs)[0]

    def _runs(self, colors: list[np.ndarray], conf: float | None = None, *,
              with_probs: bool = False) -> list[SoftPass]:
        """:meth:`_run` of several images, letterboxed to one shape when they can be and then sent
        through the model as one batch (the same outputs as one forward each, fewer calls)."""
        cfg = self.config
        boxed = [letterbox(c, (cfg.imgsz, cfg.imgsz), auto=cfg.auto, stride=32, color=pad_values(c)) for c in colors]
        groups: dict[tuple[int, ...], list[int]] = {}
        for i, (img, _, _) in enumerate(boxed):
            groups.setdefault(img.shape, []).append(i)
        outs: list[tuple[np.ndarray, np.ndarray] | None] = [None] * len(colors)
        for idx in groups.values():
            x = np.ascontiguousarray(np.stack([boxed[i][0] for i in idx]).transpose(0, 3, 1, 2), dtype=np.float32)
            x /= np.float32(255.0)
            preds, proto = self._forward(x)
            for j, i in enumerate(idx):
                outs[i] = (preds[j:j + 1], proto[j:j + 1])
        return [self._decode(color, *outs[i], boxed[i][1], boxed[i][2], conf, with_probs)
                for i, color in enumerate(colors)]

    def _decode(self, color: np.ndarray, preds: np.ndarray, proto: np.ndarray, ratio, pad,
                conf: float | None, with_probs: bool) -> SoftPass:
        """Detections and masks of one image from its forward outputs (``preds [1, 4+nc+32, A]``,
        ``proto [1, 32, h/4, w/4]``) and its letterbox ``ratio`` and ``pad``."""
        cfg = self.config
        h0, w0 = color.shape[:2]
        nc = preds.shape[1] - 4 - proto.shape[1]
        conf = cfg.conf if conf is None else conf
        det = non_max_suppression(preds, conf=conf, iou=cfg.iou, max_det=cfg.max_det, nc=nc)[0]
        mapping = list(cfg.classes) if cfg.classes is not None else list(range(nc))
        if len(mapping) != nc:
            raise ModelError(f"classes: the model has {nc} output classes, got a mapping of {len(mapping)}")
        n = det.shape[0]
        best: dict[int, SoftMask] = {}
        if n:
            boxes = scale_boxes(det[:, :4].astype(np.float64), ratio, pad, (h0, w0))
            det_cls = [mapping[int(c)] for c in det[:, 5].tolist()]
            thr = np.array([cfg.mask_threshold[c] if c < cfg.num_classes else 0.5 for c in det_cls])
            firsts = sorted({det_cls.index(c) for c in set(det_cls)}) if with_probs else []
            p = proto[0]
            logits = (det[:, 6:] @ p.reshape(p.shape[0], -1)).reshape(n, *p.shape[1:])  # [N, h/4, w/4]
            refine = {}
            if cfg.refine_classes:  # default radius: half a prototype cell in original pixels
                radius = cfg.refine_radius_px or max(1, round(4.0 / min(ratio) / 2))
                which = np.array([mapping[int(c)] in cfg.refine_classes for c in det[:, 5].tolist()])
                refine = {"guide": color[..., :3], "refine": which, "radius_px": int(radius), "eps": cfg.refine_eps}
            bm = soft_masks_in_boxes(logits, boxes, ratio, pad, (h0, w0), thresholds=thr, soft=firsts, **refine)
            inst_np = bm.masks  # [N, H, W] bool
            keep = inst_np.reshape(n, -1).any(1)
            if with_probs:
                best = {det_cls[k]: SoftMask(boxes[k], float(det[k, 4]), bp.row0, bp.col0, bp.prob, float(thr[k]))
                        for k, bp in bm.probs.items() if keep[k]}
            inst_np, boxes_np, det = inst_np[keep], boxes[keep], det[keep]
            scores_np = det[:, 4].astype(np.float64)
            cls_np = np.array([mapping[int(c)] for c in det[:, 5].tolist()], dtype=np.int64)
        else:
            boxes_np, scores_np = np.zeros((0, 4)), np.zeros(0)
            cls_np, inst_np = np.zeros(0, dtype=np.int64), np.zeros((0, h0, w0), dtype=bool)
        res = SegResult.from_detections(inst_np, boxes_np, scores_np, cls_np, cfg.num_classes, cfg.merge)
        return SoftPass(res, best)


def _rgb(color) -> np.ndarray:
    """``color`` as an array, checked to be (H, W, 3) uint8 RGB."""
    color = np.asarray(color)
    if color.ndim != 3 or color.shape[2] != 3 or color.dtype != np.uint8:
        raise ValidationError(f"color: expected (H, W, 3) uint8 RGB, got {color.shape} {color.dtype}")
    return color


def load_predictor(
    weights: str | os.PathLike[str] | None = None,
    config: PredictConfig | None = None,
    *,
    device: str = "cpu",
    refiner: Refiner | None = None,
) -> Predictor:
    """Load trained weights into a :class:`Predictor`.

    Parameters
    ----------
    weights : path, optional
        Weights file written by the trainer; default :data:`sunkit.seg.weights.DEFAULT_WEIGHTS` (the
        shipped weights).
    config : PredictConfig, optional
        Settings (default :class:`PredictConfig`). Its unset fields follow the weights: ``imgsz`` the
        training image size (else 640), ``classes`` the stored class mapping, ``zoom`` on when the
        weights were trained with zoom crops (``zoom > 0`` in their training config). Its
        ``refiner`` is loaded: ``"auto"`` uses :data:`sunkit.seg.weights.DEFAULT_REFINER` when that
        file exists and was trained on these weights (same SHA-256) and the predictor zooms.
    device : str
        Torch device.
    refiner : Refiner, optional
        A loaded refiner to use instead of ``config.refiner``.

    Returns
    -------
    Predictor
        With the edge model of ``config.edge_weights`` when the predictor zooms (``"auto"``:
        :data:`sunkit.seg.weights.DEFAULT_EDGE_WEIGHTS` when that file exists), one-pass at its own
        training size, with this config's flip and thresholds.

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
    config = PredictConfig() if config is None else config
    model, stored = load_model_file(path, config.backend)
    size = config.imgsz if config.imgsz is not None else stored["imgsz"]
    classes = config.classes if config.classes is not None else stored["classes"]
    zoom = stored["zoom"] if config.zoom is None else config.zoom
    logger.info("loaded %s (imgsz %s, classes %s, zoom %s)", path, size, classes, zoom)
    if refiner is None and config.refiner == "auto":
        refiner = matching_default_refiner(path, device, DEFAULT_REFINER) if zoom else None
    elif refiner is None and config.refiner is not None:
        from sunkit.seg.refine.model import load_refiner  # torch: only with a refiner

        refiner = load_refiner(config.refiner, device=device)
    edge = None
    edge_path = DEFAULT_EDGE_WEIGHTS if config.edge_weights == "auto" else config.edge_weights
    if zoom and edge_path is not None and (config.edge_weights != "auto" or Path(edge_path).is_file()):
        edge = load_predictor(edge_path, config.replace(imgsz=None, classes=None, zoom=False, refiner=None,
                                                        edge_weights=None), device=device)
        config = config.replace(edge_weights=os.fspath(edge_path))
    config = config.replace(imgsz=int(size) if size else 640, classes=classes, zoom=zoom)
    return Predictor(model, config, device=device, refiner=refiner, edge=edge,
                     in_channels=int(stored.get("in_channels", 3)))
