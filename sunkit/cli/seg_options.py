"""The segmentation options that ``sunkit segment`` and ``sunkit measure --masks model`` share.

Each option's help shows the real default, read from :class:`~sunkit.seg.predict_config.PredictConfig`;
:func:`predict_config` turns the options given (None = not given) into the config.
"""

from __future__ import annotations

from typing import Annotated

import typer

from sunkit.seg.predict_config import BACKENDS, EDGE_CROP_FUSIONS, TARGETS, PredictConfig

__all__ = [
    "Backend", "CentreLook", "CentreLookDeg", "Conf", "Device", "EdgeCropFlip", "EdgeCropFusion", "EdgeCropScales",
    "EdgeWeights", "FlipTta", "JoinSameHead",
    "EdgeWithMain", "MaskThreshold", "RechooseAmbiguous", "Refiner", "Target", "Zoom", "ZoomMarginVariants",
    "predict_config",
]

_D = PredictConfig()

Conf = Annotated[float | None, typer.Option(
    "--conf", min=0.0, max=1.0, help=f"Detection confidence threshold. Default: {_D.conf}.")]
Zoom = Annotated[bool | None, typer.Option(
    "--zoom/--no-zoom", help="Two-pass prediction: whole image, then a crop around the head. Default: as the "
    "weights were trained (on for the shipped weights).")]
FlipTta = Annotated[bool | None, typer.Option(
    "--flip-tta/--no-flip-tta", help="Also segment the mirrored image and fuse the two. Default: "
    f"{'on' if _D.flip_tta else 'off'}.")]
MaskThreshold = Annotated[list[float] | None, typer.Option(
    "--mask-threshold", help="Mask probability threshold; once for all classes, or twice (disc_surface, "
    f"disc_edge). Default: {' '.join(str(t) for t in _D.mask_threshold)}.")]
Refiner = Annotated[str | None, typer.Option(
    "--refiner", help="Second-stage disc-edge refiner: a file from `sunkit refine train`, 'none', or 'auto' "
    "(the shipped one, when it was trained on these weights). Default: auto.")]
EdgeWeights = Annotated[str | None, typer.Option(
    "--edge-weights", help="Single-task disc-edge model for the zoom crop of side views: a file from "
    "`sunkit train` with classes [1], 'none', or 'auto' (the shipped one when it exists). Default: auto.")]
EdgeCropScales = Annotated[list[float] | None, typer.Option(
    "--edge-crop-scales", help="The edge model's crops, as multiples of the zoom crop's side (1 among them; "
    "repeat the option), combined as --edge-crop-fusion says. Each further crop costs one or two edge forwards. "
    f"Default: {' '.join(f'{v:g}' for v in _D.edge_crop_scales)}.")]
EdgeCropFusion = Annotated[str | None, typer.Option(
    "--edge-crop-fusion", help=f"How several edge crops combine: {' or '.join(EDGE_CROP_FUSIONS)} (their "
    "probabilities averaged; or each crop's band measured and the side view's median thickness kept, by "
    f"sunkit measure). Default: {_D.edge_crop_fusion}.")]
EdgeCropFlip = Annotated[bool | None, typer.Option(
    "--edge-crop-flip/--no-edge-crop-flip", help="Flip-fuse the further edge crops as the zoom crop (else one "
    f"pass each). Default: {'on' if _D.edge_crop_flip else 'off'}.")]
EdgeWithMain = Annotated[bool | None, typer.Option(
    "--edge-with-main/--no-edge-with-main", help="Average the edge model's band with the main model's own on "
    f"the zoom crop (no further pass). Default: {'on' if _D.edge_with_main else 'off'}.")]
ZoomMarginVariants = Annotated[list[float] | None, typer.Option(
    "--zoom-margin-variants", help="Further zoom margins (repeat the option): sunkit measure also segments a "
    "side view on the zoom crop of each and keeps the measurement of median thickness. Each costs a zoom and an "
    f"edge pass. Default: {' '.join(f'{v:g}' for v in _D.zoom_margin_variants) or 'none'}.")]
Backend = Annotated[str | None, typer.Option(
    "--backend", help=f"What runs the model: {' or '.join(BACKENDS)} (ONNX Runtime, CPU; the same masks on "
    f"the benchmark card, about twice as fast). Default: {_D.backend}.")]
Target = Annotated[str | None, typer.Option(
    "--target", help=f"Which head to measure when the image shows several: {' or '.join(TARGETS)} (top: the "
    "top-scoring detection; central: the head nearest the optical axis and the camera, of plausible size, "
    f"with the disc edge at its depth). Default: {_D.target}.")]
CentreLook = Annotated[bool | None, typer.Option(
    "--centre-look/--no-centre-look", help="With --target central, also look for the target in the middle of "
    "the image at twice the first pass's scale (a small or distant head). Default: "
    f"{'on' if _D.centre_look else 'off'}.")]
CentreLookDeg = Annotated[float | None, typer.Option(
    "--centre-look-deg", help="Take the centre look only when the whole image gives no target within this "
    f"angle of the optical axis (degrees; 0 = every capture). Default: {_D.centre_look_deg:g}.")]
JoinSameHead = Annotated[bool | None, typer.Option(
    "--join-same-head/--no-join-same-head", help="With --target central, zoom on the target's own detections "
    f"(its disc and band) only. Default: {'on' if _D.join_same_head else 'off'}.")]
RechooseAmbiguous = Annotated[bool | None, typer.Option(
    "--rechoose-ambiguous/--no-rechoose-ambiguous", help="With --target central, measure a front view whose "
    "target was a close call again on the runner-up head when its diameter disagrees with the side view's, and "
    f"keep that when the views then agree. Default: {'on' if _D.rechoose_ambiguous else 'off'}.")]
RechooseAmbiguousSide = Annotated[bool | None, typer.Option(
    "--rechoose-ambiguous-side/--no-rechoose-ambiguous-side", help="With --target central, the same for side "
    "views: measure a side view whose target was a close call again on the runner-up head when its diameter "
    f"disagrees with the front's, and keep that when they then agree. Default: "
    f"{'on' if _D.rechoose_ambiguous_side else 'off'}.")]
ResolveIndistinct = Annotated[bool | None, typer.Option(
    "--resolve-indistinct/--no-resolve-indistinct", help="With --target central, measure a view whose target "
    "could not be told apart from another head on each of the two, and keep the one that alone agrees with the "
    f"plant's other view. Default: {'on' if _D.resolve_indistinct else 'off'}.")]
Device = Annotated[str, typer.Option(
    "--device", help="Torch device of the model (cpu, cuda, cuda:1; the onnx backend runs on the CPU only). "
    "Default: cpu.")]


def predict_config(*, conf: float | None = None, zoom: bool | None = None, flip_tta: bool | None = None,
                   mask_threshold: list[float] | None = None, refiner: str | None = None,
                   edge_weights: str | None = None, backend: str | None = None,
                   target: str | None = None, centre_look: bool | None = None,
                   centre_look_deg: float | None = None, join_same_head: bool | None = None,
                   rechoose_ambiguous: bool | None = None, rechoose_ambiguous_side: bool | None = None,
                   resolve_indistinct: bool | None = None,
                   edge_crop_scales: list[float] | None = None, edge_crop_fusion: str | None = None,
                   edge_crop_flip: bool | None = None,
                   zoom_margin_variants: list[float] | None = None,
                   edge_with_main: bool | None = None) -> PredictConfig:
    """The :class:`PredictConfig` of the options given (None: the default); ``'none'`` switches the
    refiner or the edge model off.

    Raises
    ------
    ValidationError
        An option has an impossible value (the config's own checks).
    """
    options = {"conf": conf, "zoom": zoom, "flip_tta": flip_tta,
               "mask_threshold": tuple(mask_threshold) if mask_threshold else None, "refiner": refiner,
               "edge_weights": edge_weights, "backend": backend, "target": target, "centre_look": centre_look,
               "centre_look_deg": centre_look_deg, "join_same_head": join_same_head,
               "rechoose_ambiguous": rechoose_ambiguous, "rechoose_ambiguous_side": rechoose_ambiguous_side,
               "resolve_indistinct": resolve_indistinct,
               "edge_crop_scales": tuple(edge_crop_scales) if edge_crop_scales else None,
               "edge_crop_fusion": edge_crop_fusion, "edge_crop_flip": edge_crop_flip,
               "zoom_margin_variants": tuple(zoom_margin_variants) if zoom_margin_variants else None,
               "edge_with_main": edge_with_main}
    config = PredictConfig(**{k: v for k, v in options.items() if v is not None})
    if refiner is not None and refiner.lower() == "none":
        config = config.replace(refiner=None)
    if edge_weights is not None and edge_weights.lower() == "none":
        config = config.replace(edge_weights=None)
    return config
