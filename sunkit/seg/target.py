"""Which head is the plant measured: the target among several heads in one capture.

In a field capture of one plant the image also shows its neighbours' heads (behind it, beside it,
sometimes nearer than it). The model finds every head it sees; this module picks the one the capture
is of, from the first (whole-image) pass, with the depth image:

1. **Candidates**: the first pass's disc-surface and disc-edge detections above ``conf``
   (``rule.conf``; a side view often shows a head's band alone), one per head
   (:func:`distinct_heads`): a second detection of one head (a fragment, a duplicate, a disc and its
   band) is merged by its box and depth; a neighbour that overlaps the target in the image lies at
   another depth. Each candidate gets the
   median valid depth of its mask (mm), the 3-D width of its box at that depth (``box long side px
   x depth / fx``, mm) and the angle between the optical axis and the ray through its box centre
   (degrees).
2. **Plausible size and place**: candidates whose 3-D width lies outside ``[min_width_mm,
   max_width_mm]`` (a leaf blob, a wall of heads merged into one box) are not heads of a plant, and
   a head more than ``max_off_axis_deg`` off the optical axis is not the plant the capture is
   aimed at; when the only heads of plausible size are that far off, the target is not in view
   (the model missed it) and the capture fails rather than measuring a neighbour.
3. **The target**: the plausible candidate with the lowest cost ``off_axis_deg + depth_weight_deg_per_m
   x depth_m``: the head the camera is aimed at, the nearer of two about as central. A capture is
   taken of its plant, centred on it (the data contract); a neighbour is off-axis or behind it.
4. **Ambiguity**: when the second-best plausible candidate's cost is within ``ambiguous_deg`` of the
   best, the choice is flagged ``target_ambiguous``; within ``indistinct_deg`` the target cannot be
   told apart and the capture fails with that reason rather than measuring a neighbour.
5. **A second look** (:func:`choose_target`; ``PredictConfig.centre_look``): the model also looks at
   the image's middle at twice the whole image's scale, and those detections join the candidates
   before the choice, so that a small or distant target, too coarse in the whole image, is one.
   The zoom crop then spans the target's own detections, the disc and band merged into it in 1
   (:meth:`HeadChoice.zoom_box`), not another class's best detection that meets its box, which can
   be a neighbour's.

Then, after the zoom pass on the target's crop (:func:`select_target_instances`), the disc surface
is the disc-surface detection that overlaps the target's first-pass box most, and the disc edge is
the best disc-edge detection that touches that disc in the image *and*, in 3-D, lies nearer the
target than any other candidate head (box centre back-projected at the median depth of its mask):
a neighbour's rim next to the target in the image but a head's depth behind it is not the
target's rim.

Everything is numpy: pixels, millimetres, the camera frame (x right, y down, z forward).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sunkit.errors import MeasurementError, ValidationError
from sunkit.seg.result import SegResult

__all__ = ["INDISTINCT", "HeadChoice", "TargetRule", "choose_head", "choose_runner_up", "choose_target",
           "distinct_heads", "select_target_instances"]

SURFACE, EDGE = 0, 1

INDISTINCT = "target head cannot be told apart"
"""How the error of a capture whose two most central heads cost about the same begins."""


@dataclass(frozen=True)
class TargetRule:
    """Settings of the target choice (module docstring).

    Attributes
    ----------
    conf : float
        First-pass disc-surface detections above this are candidate heads.
    min_width_mm, max_width_mm : float
        Plausible 3-D width of a head's box (mm).
    depth_weight_deg_per_m : float
        Cost of one metre of depth, in degrees off the optical axis.
    ambiguous_deg : float
        Cost margin to the runner-up below which the choice is flagged ``target_ambiguous``.
    indistinct_deg : float
        Cost margin below which the target cannot be told apart (the capture fails).
    same_head_mm : float
        Two overlapping disc-surface detections whose median depths differ by less than this (mm)
        are one head.
    max_off_axis_deg : float
        A head whose box centre lies further than this off the optical axis (degrees) is not the
        plant measured (a capture is aimed at its plant); when every head of plausible size is
        further off, the target is not in view and the capture fails.
    centre_look_deg : float
        With a second look at the image's middle (:func:`choose_target`), it is taken only when the
        whole image gives no target within this angle of the optical axis (no plausible head there,
        or a choice that fails); 0 = always.
    """

    conf: float = 0.25
    min_width_mm: float = 50.0
    max_width_mm: float = 500.0
    depth_weight_deg_per_m: float = 4.0
    ambiguous_deg: float = 4.0
    indistinct_deg: float = 1.0
    same_head_mm: float = 80.0
    max_off_axis_deg: float = 20.0
    centre_look_deg: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.conf <= 1.0:
            raise ValidationError(f"TargetRule.conf: expected a value in [0, 1], got {self.conf!r}")
        if not 0.0 < self.min_width_mm < self.max_width_mm:
            raise ValidationError(
                f"TargetRule: expected 0 < min_width_mm < max_width_mm, got {self.min_width_mm!r}, {self.max_width_mm!r}")
        if not 0.0 <= self.indistinct_deg <= self.ambiguous_deg:
            raise ValidationError(
                f"TargetRule: expected 0 <= indistinct_deg <= ambiguous_deg, got {self.indistinct_deg!r}, "
                f"{self.ambiguous_deg!r}")
        if self.depth_weight_deg_per_m < 0 or self.same_head_mm <= 0:
            raise ValidationError("TargetRule: depth_weight_deg_per_m must be >= 0 and same_head_mm > 0")
        if not 0.0 <= self.centre_look_deg <= 90.0:
            raise ValidationError(f"TargetRule.centre_look_deg: expected a value in [0, 90], got {self.centre_look_deg!r}")
        if not 0.0 < self.max_off_axis_deg <= 90.0:
            raise ValidationError(f"TargetRule.max_off_axis_deg: expected a value in (0, 90], got {self.max_off_axis_deg!r}")


@dataclass(frozen=True)
class HeadChoice:
    """The target head of a first-pass result.

    Attributes
    ----------
    index : int or None
        Detection index (in the first-pass result) of the target; None when no head was found.
    n_heads : int
        Candidate heads seen (:func:`distinct_heads`).
    n_plausible : int
        Those of a plausible 3-D size within ``max_off_axis_deg`` of the optical axis.
    ambiguous : bool
        The runner-up's cost is within ``rule.ambiguous_deg`` of the target's.
    margin_deg : float
        Cost margin to the runner-up (inf with one plausible head).
    box : (4,) float64 or None
        The target's first-pass box (px).
    depth_mm : float
        The target's median depth (mm; nan without a target).
    intrinsics : (fx, fy, cx, cy) or None
        The pinhole intrinsics the choice used (px).
    members : tuple of int
        The first-pass detections merged into the target as one head (its own index first).
    costs : dict
        Per candidate index, its ``off_axis_deg``, ``depth_mm``, ``width_mm``, ``cost`` (nan when
        implausible) and ``centre_mm`` (its box centre back-projected at its depth, camera frame).
    """

    index: int | None
    n_heads: int
    n_plausible: int
    ambiguous: bool
    margin_deg: float
    box: np.ndarray | None = field(default=None, repr=False)
    depth_mm: float = float("nan")
    costs: dict = field(default_factory=dict, repr=False)
    intrinsics: tuple[float, float, float, float] | None = field(default=None, repr=False)
    members: tuple[int, ...] = ()

    def zoom_box(self, first: SegResult) -> np.ndarray | None:
        """The box (xyxy px) around the target's own first-pass detections (:attr:`members`: the
        detections :func:`distinct_heads` merged into it, its disc and its band); None without a
        target."""
        if self.index is None:
            return None
        b = first.boxes[list(self.members or (self.index,))]
        return np.array([b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max()], dtype=np.float64)


def _median_depth(depth_mm: np.ndarray, mask: np.ndarray, box: np.ndarray | None = None) -> float:
    """Median valid depth (mm) under ``mask``, read inside ``box`` (xyxy px) when given (the mask is
    empty outside its box, and the crop is cheaper than the whole image)."""
    if box is not None:
        h, w = mask.shape
        x0, y0 = max(int(np.floor(box[0])), 0), max(int(np.floor(box[1])), 0)
        x1, y1 = min(int(np.ceil(box[2])) + 1, w), min(int(np.ceil(box[3])) + 1, h)
        depth_mm, mask = depth_mm[y0:y1, x0:x1], mask[y0:y1, x0:x1]
    d = depth_mm[mask]
    d = d[d > 0]
    return float(np.median(d)) if d.size else float("nan")


def _centre_inside(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether box ``a``'s centre lies inside box ``b`` (xyxy, px)."""
    cx, cy = (a[0] + a[2]) / 2, (a[1] + a[3]) / 2
    return bool(b[0] <= cx <= b[2] and b[1] <= cy <= b[3])


def _rows_overlap(a: np.ndarray, b: np.ndarray) -> float:
    """Shared rows of two xyxy boxes, as a fraction of the shorter box's height."""
    shared = min(a[3], b[3]) - max(a[1], b[1])
    return max(shared, 0.0) / max(min(a[3] - a[1], b[3] - b[1]), 1e-9)


def _centre_mm(box: np.ndarray, z: float, intrinsics: tuple[float, float, float, float]) -> np.ndarray:
    """A box centre back-projected at depth ``z`` (mm, camera frame)."""
    fx, fy, cx, cy = intrinsics
    u, v = (box[0] + box[2]) / 2 - 0.5, (box[1] + box[3]) / 2 - 0.5  # pixel edges to OpenCV pixel centres
    return np.array([(u - cx) * z / fx, (v - cy) * z / fy, z])


def distinct_heads(first: SegResult, depth_mm: np.ndarray, intrinsics: tuple[float, float, float, float],
                   rule: TargetRule | None = None) -> list[int]:
    """The first pass's detections above ``rule.conf`` that are heads, one per head.

    A head is seen as a disc-surface detection, a disc-edge detection (a side view often shows the
    band alone) or both.

    Parameters
    ----------
    first : SegResult
        Detections sorted by score.
    depth_mm : (H, W) float
        Depth in mm, 0 where there is none.
    intrinsics : (fx, fy, cx, cy)
        Pinhole intrinsics of the image (px).
    rule : TargetRule, optional

    Returns
    -------
    list of int
        Detection indices, by descending score, one per head. Two disc-surface detections are one
        head when the box centre of one lies inside the other's box at a median depth within
        ``rule.same_head_mm`` (a fragment, a duplicate; at another depth it is a neighbour that
        overlaps in the image); a disc and a band, or two bands (a side view's band often comes in
        pieces whose depths differ by the head's size), when their back-projected box centres are
        closer than 0.75 of the larger 3-D box width (a head's radius and a half; for two bands
        sharing at least half their rows, the width of the two boxes together).
    """
    return [i for i, _, _ in _head_groups(first, depth_mm, intrinsics, TargetRule() if rule is None else rule)]


def _head_groups(first: SegResult, depth_mm: np.ndarray, intrinsics: tuple[float, float, float, float],
                 rule: TargetRule) -> list[tuple[int, float, list[int]]]:
    """:func:`distinct_heads` with each head's median depth (mm, NaN without depth) and the detections
    merged into it (its own index first)."""
    fx = intrinsics[0]
    kept: list[tuple[int, float]] = []
    members: list[list[int]] = []
    for i in np.flatnonzero(np.isin(first.classes, (SURFACE, EDGE)) & (first.scores > rule.conf)):
        i = int(i)
        b = first.boxes[i]
        z = _median_depth(depth_mm, first.instance_masks[i], b)
        same = False
        for n, (k, zk) in enumerate(kept):
            bk = first.boxes[k]
            both_discs = first.classes[k] == first.classes[i] == SURFACE
            if both_discs or not (math.isfinite(z) and math.isfinite(zk)):
                same = (_centre_inside(b, bk) or _centre_inside(bk, b)) and not abs(z - zk) >= rule.same_head_mm
            else:  # a disc and its band, or two pieces of one band (its sides lie at different depths)
                width = max(max(b[2] - b[0], b[3] - b[1]) * z, max(bk[2] - bk[0], bk[3] - bk[1]) * zk) / fx
                if first.classes[k] == first.classes[i] == EDGE and _rows_overlap(b, bk) >= 0.5:
                    # side by side in the same rows: the pieces span the band together
                    union = max(b[2], bk[2]) - min(b[0], bk[0])
                    width = max(width, union * (z + zk) / 2 / fx)
                same = float(np.linalg.norm(_centre_mm(b, z, intrinsics) - _centre_mm(bk, zk, intrinsics))) < 0.75 * width
            if same:
                members[n].append(i)
                break
        if not same:
            kept.append((i, z))
            members.append([i])
    return [(i, z, m) for (i, z), m in zip(kept, members, strict=True)]


def choose_head(first: SegResult, depth_mm: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                rule: TargetRule | None = None) -> HeadChoice:
    """Pick the target head among a first pass's heads (:func:`distinct_heads`: disc-surface and
    disc-edge detections, one per head).

    Parameters
    ----------
    first : SegResult
        First-pass (whole-image) result, detections sorted by score.
    depth_mm : (H, W) float
        Depth in mm, 0 where there is none.
    fx, fy, cx, cy : float
        Pinhole intrinsics of the colour image (px).
    rule : TargetRule, optional

    Returns
    -------
    HeadChoice

    Raises
    ------
    MeasurementError
        Several plausible heads whose costs are within ``rule.indistinct_deg``: the target cannot be
        told apart; or heads of plausible size, none within ``rule.max_off_axis_deg`` of the optical
        axis: the target is not in view.
    """
    rule = TargetRule() if rule is None else rule
    groups = _head_groups(first, depth_mm, (fx, fy, cx, cy), rule)
    heads = [(i, z) for i, z, _ in groups]
    costs: dict[int, dict[str, float]] = {}
    for i, z in heads:
        x1, y1, x2, y2 = (float(v) for v in first.boxes[i])
        u, v = (x1 + x2) / 2 - 0.5, (y1 + y2) / 2 - 0.5  # pixel-edge to OpenCV pixel-centre coordinates
        off = math.degrees(math.atan(math.hypot((u - cx) / fx, (v - cy) / fy)))
        width = max(x2 - x1, y2 - y1) * z / fx if math.isfinite(z) else float("nan")
        ok = math.isfinite(width) and rule.min_width_mm <= width <= rule.max_width_mm
        cost = off + rule.depth_weight_deg_per_m * z / 1000.0 if ok else float("nan")
        costs[i] = {"off_axis_deg": off, "depth_mm": z, "width_mm": width, "cost": cost,
                    "centre_mm": _centre_mm(first.boxes[i], z, (fx, fy, cx, cy))}
    sized = [i for i, c in costs.items() if math.isfinite(c["cost"])]
    plausible = sorted((costs[i]["cost"], i) for i in sized if costs[i]["off_axis_deg"] <= rule.max_off_axis_deg)
    if sized and not plausible:
        nearest = min(costs[i]["off_axis_deg"] for i in sized)
        raise MeasurementError(
            f"target head not in view: {len(sized)} head(s) of plausible size, the nearest {nearest:.1f} deg off the "
            f"optical axis (a capture is aimed at its plant: at most {rule.max_off_axis_deg:g} deg)")
    if not plausible:
        return HeadChoice(None, len(heads), 0, False, float("inf"), costs=costs, intrinsics=(fx, fy, cx, cy))
    best_cost, best = plausible[0]
    margin = plausible[1][0] - best_cost if len(plausible) > 1 else float("inf")
    if margin < rule.indistinct_deg:
        raise MeasurementError(
            f"{INDISTINCT}: {len(plausible)} heads of plausible size, the two most "
            f"central within {margin:.1f} deg of each other (indistinct below {rule.indistinct_deg} deg)")
    own = next(m for i, _, m in groups if i == best)
    return HeadChoice(best, len(heads), len(plausible), margin < rule.ambiguous_deg, float(margin),
                      first.boxes[best].astype(np.float64), costs[best]["depth_mm"], costs, (fx, fy, cx, cy),
                      tuple(own))


def choose_target(first: SegResult, depth_mm: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                  rule: TargetRule | None = None,
                  look: Callable[[], SegResult] | None = None) -> tuple[HeadChoice, SegResult]:
    """:func:`choose_head`, with a second look at the image's middle where the whole image does not
    settle the target.

    Parameters
    ----------
    first, depth_mm, fx, fy, cx, cy, rule :
        As :func:`choose_head`.
    look : callable, optional
        ``() -> SegResult``: detections of the image's middle at a finer scale, in image pixels
        (:meth:`sunkit.seg.predict.Predictor.centre_look_pass`). They join ``first``'s and the
        choice is made again when the target ``first`` gives lies more than
        ``rule.centre_look_deg`` off the optical axis, when it has none, or when the choice fails
        (with ``centre_look_deg`` 0, always); None: ``first`` alone.

    Returns
    -------
    (HeadChoice, SegResult)
        The choice and the result its indices refer to (``first``, or ``first`` joined with the look).

    Raises
    ------
    MeasurementError
        As :func:`choose_head`, from the last choice made.
    """
    rule = TargetRule() if rule is None else rule
    if look is not None and rule.centre_look_deg > 0:
        try:
            head = choose_head(first, depth_mm, fx, fy, cx, cy, rule)
            if head.index is not None and head.costs[head.index]["off_axis_deg"] <= rule.centre_look_deg:
                return head, first
        except MeasurementError:
            pass
    if look is None:
        return choose_head(first, depth_mm, fx, fy, cx, cy, rule), first
    both = first.joined(look())
    return choose_head(both, depth_mm, fx, fy, cx, cy, rule), both


def choose_runner_up(first: SegResult, depth_mm: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                     rule: TargetRule | None = None,
                     look: Callable[[], SegResult] | None = None) -> tuple[HeadChoice, SegResult]:
    """The head :func:`choose_target` ranks second: its choice's detections (:attr:`HeadChoice.members`)
    left out, the choice made again among the rest (never failing as indistinct: the runner-up of a
    close call is wanted). For a second opinion on a close call (``sunkit.batch.rechoose``).

    Parameters and returns as :func:`choose_target`; a result without a target is returned as it is.

    Raises
    ------
    MeasurementError
        As :func:`choose_head`: no plausible head is left.
    """
    rule = TargetRule() if rule is None else rule
    head, pool = choose_target(first, depth_mm, fx, fy, cx, cy, rule, look)
    if head.index is None:
        return head, pool
    keep = np.ones(len(pool.scores), dtype=bool)
    keep[list(head.members or (head.index,))] = False
    rest = pool.subset(keep)
    return choose_head(rest, depth_mm, fx, fy, cx, cy, dataclasses.replace(rule, indistinct_deg=0.0)), rest


def _overlap(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection area of two xyxy boxes (px^2)."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return max(w, 0.0) * max(h, 0.0)


def select_target_instances(result: SegResult, head: HeadChoice, depth_mm: np.ndarray,
                            *, grow: float = 0.25) -> tuple[np.ndarray, dict]:
    """The class masks of the target's instances in a (second-pass) result.

    Parameters
    ----------
    result : SegResult
        The predictor's result on the whole image (zoom pass pasted back).
    head : HeadChoice
        :func:`choose_head` of the first pass (its ``box``, its candidates' ``centre_mm`` and the
        intrinsics).
    depth_mm : (H, W) float
        Depth in mm, 0 where there is none.
    grow : float
        A disc-edge box touches the disc when it meets the disc's box grown by this fraction of its
        size on each side.

    Returns
    -------
    masks : (C, H, W) bool
        The target's disc surface (the disc-surface detection overlapping the target's first-pass
        box most) and disc edge (the best-scoring one that touches that disc and lies nearer the
        target than any other candidate head in 3-D); empty where none belongs to it.
    info : dict
        ``surface`` and ``edge``: the chosen detection indices (None when none), and
        ``edge_rejected``: disc-edge detections skipped as nearer another head.
    """
    masks = np.zeros_like(result.masks)
    info: dict = {"surface": None, "edge": None, "edge_rejected": 0}
    if head.box is None:
        return result.masks.copy(), info
    surf = [int(i) for i in np.flatnonzero(result.classes == SURFACE)]
    if surf:
        s = max(surf, key=lambda i: (_overlap(result.boxes[i], head.box), result.scores[i]))
        if _overlap(result.boxes[s], head.box) > 0:
            info["surface"] = s
            masks[SURFACE] = result.instance_masks[s]
    disc_box = result.boxes[info["surface"]] if info["surface"] is not None else head.box
    w, h = disc_box[2] - disc_box[0], disc_box[3] - disc_box[1]
    near = disc_box + np.array([-w, -h, w, h]) * grow
    heads = {i: c["centre_mm"] for i, c in head.costs.items() if np.all(np.isfinite(c["centre_mm"]))}
    for i in np.flatnonzero(result.classes == EDGE):  # sorted by score: the first that belongs wins
        if _overlap(result.boxes[i], near) <= 0:
            continue
        if len(heads) > 1 and head.index in heads and head.intrinsics is not None:
            z = _median_depth(depth_mm, result.instance_masks[i], result.boxes[i])
            if math.isfinite(z):
                p = _centre_mm(result.boxes[i], z, head.intrinsics)
                nearest = min(heads, key=lambda k: float(np.linalg.norm(heads[k] - p)))
                if nearest != head.index:
                    info["edge_rejected"] += 1
                    continue
        info["edge"] = int(i)
        masks[EDGE] = result.instance_masks[i]
        break
    return masks, info
