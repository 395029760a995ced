"""Shipped model weights: a small, self-describing file and its loader.

A weights file is a ``torch.save`` of a plain dict (loadable with ``weights_only=True``):

===================  =====================================================================
key                  meaning
===================  =====================================================================
``format``           ``"sunkit-seg-weights/1"``
``model_state``      the model's ``state_dict`` (EMA weights, float16)
``variant``          registry name (``mbla-yolo``, ...), ``scale`` (``n``)
``num_classes``      classes of the head
``classes``          dataset class of each head class (``[0, 1]``; ``[1]`` for an edge-only model)
``class_names``      names of the head classes (``["disc_surface", "disc_edge"]``)
``imgsz``            training image size in pixels (the default inference size)
``in_channels``      optional: 4 for an RGB + depth model (:mod:`sunkit.seg.depth_channel`); absent: 3
``proto_skip``       optional: true for a model whose prototypes read the stride-4 features; absent: false
``train_config``     the :class:`sunkit.seg.train_config.TrainConfig` as a dict
``train_resolved``   what the run resolved (:class:`sunkit.seg.resolved.ResolvedTraining` as a dict)
``epochs``           epochs trained; ``wall_time_s`` training time; ``device`` where it ran
``metrics``          validation metrics of the exported epoch (``{}`` when none were computed)
``sunkit_version``   package version and ``git_revision`` of the code that trained it
``ensemble_states``  optional: the further members' state dicts of an anchor-wise ensemble
                     (:class:`sunkit.seg.ensemble.EnsembleSeg`; ``model_state`` is member 0)
``ensemble_members`` with it: per member, where it came from (``source``), ``epochs``,
                     ``wall_time_s``, ``train_config``, ``metrics`` and ``git_revision``
                     (``averaged_members``: the same for a parameter average, :func:`save_average`)
===================  =====================================================================

:func:`save_ensemble` writes an ensemble file from weights files or checkpoints of one variant
(:func:`save_average` their parameter average, one model);
:func:`load_weights` returns an :class:`~sunkit.seg.ensemble.EnsembleSeg` for it, which the predictor
uses like one model. :func:`export_weights` turns a training checkpoint into a weights file.

:data:`DEFAULT_WEIGHTS` and :data:`DEFAULT_REFINER` are the paths of the shipped files. torch is
imported inside the functions that read or write tensors, so that those paths import fast.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import sunkit
from sunkit.errors import DataFileError, ModelError
from sunkit.io import CLASS_NAMES

__all__ = [
    "DEFAULT_EDGE_WEIGHTS",
    "DEFAULT_REFINER",
    "DEFAULT_WEIGHTS",
    "WEIGHTS_FORMAT",
    "checkpoint_to_weights",
    "export_weights",
    "load_weights",
    "read_weights_meta",
    "resolve_weights",
    "save_average",
    "save_ensemble",
    "save_weights",
]

#: The shipped segmentation weights, ``sunkit/weights/mbla-yolo.pt`` (may not exist in a fresh checkout).
DEFAULT_WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "mbla-yolo.pt"
#: The shipped second-stage edge refiner (:mod:`sunkit.seg.refine`), used by default only with the
#: weights it was trained on (their SHA-256 is in its metadata); absent means no refiner.
DEFAULT_REFINER = Path(__file__).resolve().parents[1] / "weights" / "edge-refiner.pt"
#: The shipped single-task disc-edge model (one class, trained on side-view zoom crops), used by
#: default for the zoom crop's disc edge when it exists (``PredictConfig.edge_weights="auto"``);
#: absent means the main model's own edge.
DEFAULT_EDGE_WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "mbla-yolo-edge.pt"
#: Names that stand for the shipped files wherever a weights path is read for training
#: (``sunkit train --init-weights shipped``): the two-class model and the disc-edge model.
SHIPPED = {"shipped": DEFAULT_WEIGHTS, "shipped-edge": DEFAULT_EDGE_WEIGHTS}
WEIGHTS_FORMAT = "sunkit-seg-weights/1"


def resolve_weights(path: str | os.PathLike[str]) -> Path:
    """``path`` as a file path: ``"shipped"`` and ``"shipped-edge"`` (:data:`SHIPPED`) name the
    shipped weights, anything else is a path."""
    return SHIPPED.get(os.fspath(path), Path(path))
_REQUIRED = ("model_state", "variant", "num_classes", "class_names", "imgsz")
_TENSORS = ("model_state", "ensemble_states")


def _half(state: dict) -> dict:
    return {k: (v.detach().half() if v.is_floating_point() else v.detach()).cpu().clone() for k, v in state.items()}


def save_weights(state: dict, path: str | Path, *, meta: dict, members: list[dict] | None = None) -> Path:
    """Write a weights file atomically (temporary file, then ``os.replace``).

    Parameters
    ----------
    state : dict
        A model ``state_dict``; floating-point tensors are stored as float16.
    path : path
        Output file.
    meta : dict
        The other keys of the table in the module docstring (``variant``, ``num_classes``,
        ``class_names``, ``imgsz`` required).
    members : list of dict, optional
        Further state dicts of the same architecture: the file then holds an ensemble
        (``ensemble_states``; see :func:`save_ensemble`).

    Returns
    -------
    Path
        ``path``.
    """
    missing = [k for k in _REQUIRED if k != "model_state" and k not in meta]
    if missing:
        raise ModelError(f"{path}: weights metadata is missing {', '.join(missing)}")
    import torch  # heavy: only when a file is written

    payload = {"format": WEIGHTS_FORMAT, **meta, "model_state": _half(state)}
    if members:
        payload["ensemble_states"] = [_half(m) for m in members]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def _read(path: Path) -> dict:
    """Load a weights file, or a training checkpoint converted to the weights layout."""
    if not path.is_file():
        raise DataFileError(f"{path}: weights file not found")
    import torch  # heavy: only when a file is read

    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, ValueError, OSError, pickle.UnpicklingError) as e:
        raise ModelError(f"{path}: not a readable weights file ({e})") from None
    if isinstance(payload, dict) and "ema" in payload and "config" in payload:
        payload = checkpoint_to_weights(payload)
    if not isinstance(payload, dict) or any(k not in payload for k in _REQUIRED):
        got = sorted(payload) if isinstance(payload, dict) else type(payload).__name__
        raise ModelError(f"{path}: expected a sunkit weights dict with keys {list(_REQUIRED)}, got {got}")
    return payload


def read_weights_meta(path: str | Path | None = None) -> dict:
    """Everything in a weights file except the tensors (``path`` defaults to the shipped weights)."""
    payload = _read(Path(path) if path is not None else DEFAULT_WEIGHTS)
    return {k: v for k, v in payload.items() if k not in _TENSORS}


def save_ensemble(sources: list[str | Path], path: str | Path, *, max_mb: float = 12.0) -> Path:
    """Write an anchor-wise ensemble of trained models as one weights file.

    Parameters
    ----------
    sources : list of path
        Two or more weights files or training checkpoints (their EMA weights) of one variant, scale,
        class list and image size. The first gives the file's metadata (``train_config``, ``imgsz``,
        ``epochs``, ...; the predictor's defaults such as zoom follow it).
    path : path
        Output file.
    max_mb : float
        Refuse to leave a file larger than this (MiB).

    Returns
    -------
    Path

    Raises
    ------
    ModelError
        Fewer than two sources, a source that is itself an ensemble, members that differ in
        architecture, classes or image size, or a file over ``max_mb``.
    """
    payloads, meta = _members(sources, path, "ensemble_members")
    out = save_weights(payloads[0]["model_state"], path, meta=meta, members=[pl["model_state"] for pl in payloads[1:]])
    size_mb = out.stat().st_size / 2**20
    if size_mb > max_mb:
        out.unlink()
        raise ModelError(f"{out}: the ensemble is {size_mb:.1f} MiB, over the {max_mb} MiB limit")
    return out


def _members(sources: list[str | Path], path: str | Path, key: str) -> tuple[list[dict], dict]:
    """The payloads of two or more compatible weights files and the metadata of a file made of them
    (the first's, with ``key``: where each member came from)."""
    if len(sources) < 2:
        raise ModelError(f"{path}: needs at least two weights files, got {len(sources)}")
    payloads = [_read(Path(s)) for s in sources]
    keys = ("variant", "scale", "num_classes", "classes", "imgsz", "in_channels", "proto_skip")
    ref = {k: payloads[0].get(k) for k in keys}
    for src, pl in zip(sources, payloads, strict=True):
        if "ensemble_states" in pl:
            raise ModelError(f"{src}: is already an ensemble; list its sources instead")
        got = {k: pl.get(k) for k in keys}
        if got != ref:
            raise ModelError(f"{src}: {got} does not match the first member {ref}")
    meta = {k: v for k, v in payloads[0].items() if k not in _TENSORS and k != "format"}
    meta[key] = [
        {"source": str(src), **{k: pl.get(k) for k in ("epochs", "wall_time_s", "train_config", "metrics", "git_revision")}}
        for src, pl in zip(sources, payloads, strict=True)
    ]
    return payloads, meta


def save_average(sources: list[str | Path], path: str | Path) -> Path:
    """Write the parameter average of trained models of one architecture as one weights file.

    The models should be fine-tunes from one start (a "model soup"): the element-wise mean of their
    floating-point tensors (the EMA weights and the batch-norm statistics) is one model again, at
    the cost of one at inference, unlike :func:`save_ensemble`.

    Parameters
    ----------
    sources : list of path
        Two or more weights files or training checkpoints of one variant, scale, class list and
        image size; the first gives the file's metadata, ``averaged_members`` records all.
    path : path
        Output file.

    Returns
    -------
    Path

    Raises
    ------
    ModelError
        Fewer than two sources, an ensemble among them, members that differ in architecture,
        classes or image size, or state dicts with other keys or shapes.
    """
    payloads, meta = _members(sources, path, "averaged_members")
    states = [pl["model_state"] for pl in payloads]
    avg = {}
    for name, ref in states[0].items():
        vals = [st.get(name) for st in states]
        if any(v is None or tuple(v.shape) != tuple(ref.shape) for v in vals):
            raise ModelError(f"{path}: the members' tensor {name!r} differs in presence or shape")
        avg[name] = sum(v.float() for v in vals) / len(vals) if ref.is_floating_point() else ref
    if any(set(st) != set(states[0]) for st in states):
        raise ModelError(f"{path}: the members' state dicts have different keys")
    return save_weights(avg, path, meta=meta)


def load_weights(path: str | Path | None = None, *, device="cpu"):
    """Build the model a weights file describes and load its weights (float32, eval mode).

    Parameters
    ----------
    path : path, optional
        Weights file; default :data:`DEFAULT_WEIGHTS`.  A training checkpoint (``last.pt`` /
        ``best.pt`` written by :func:`sunkit.seg.train.train`) is accepted too: its EMA weights are used.
    device : str or torch.device
        Where to put the model.

    Returns
    -------
    model : sunkit.seg.model.SegModel or sunkit.seg.ensemble.EnsembleSeg
        In eval mode, float32 (an ensemble for a file with ``ensemble_states``).
    meta : dict
        The file's metadata (see the module docstring), without the tensors.

    Raises
    ------
    DataFileError
        The file does not exist.
    ModelError
        The file is not a sunkit weights file or its tensors do not fit the described model.
    """
    from sunkit.seg.model import build_model  # heavy (torch): only when a model is built

    path = Path(path) if path is not None else DEFAULT_WEIGHTS
    payload = _read(path)
    models = []
    for states in [payload["model_state"], *payload.get("ensemble_states", [])]:
        model = build_model(
            payload["variant"], num_classes=int(payload["num_classes"]), scale=payload.get("scale", "n"),
            in_channels=int(payload.get("in_channels", 3)), proto_skip=bool(payload.get("proto_skip", False)),
        )
        state = {k: (v.float() if v.is_floating_point() else v) for k, v in states.items()}
        try:
            model.load_state_dict(state)
        except RuntimeError as e:
            first = str(e).strip().splitlines()[0]
            raise ModelError(f"{path}: weights do not fit variant {payload['variant']!r} ({first})") from None
        models.append(model)
    if len(models) > 1:
        from sunkit.seg.ensemble import EnsembleSeg

        model = EnsembleSeg(models)
    model.to(device).eval()
    return model, {k: v for k, v in payload.items() if k not in _TENSORS}


def checkpoint_to_weights(checkpoint: dict | str | Path) -> dict:
    """The weights-file payload (EMA state and the metadata of the module docstring) of a checkpoint.

    Parameters
    ----------
    checkpoint : dict or path
        A training checkpoint (``last.pt`` / ``best.pt`` of :func:`sunkit.seg.train.train`) or its
        loaded dict (keys ``ema``, ``config``, ``epoch``, ``wall_time_s``, ...).

    Returns
    -------
    dict
        ``model_state`` (the EMA state dict) and the metadata keys of a weights file.

    Raises
    ------
    DataFileError
        The checkpoint file does not exist.
    """
    if not isinstance(checkpoint, dict):
        path = Path(checkpoint)
        if not path.is_file():
            raise DataFileError(f"{path}: checkpoint not found")
        import torch  # heavy: only when a file is read

        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    cfg = checkpoint["config"]
    res = checkpoint.get("resolved") or cfg.get("_resolved", {})
    classes = res.get("classes") or (cfg["classes"] if cfg.get("classes") is not None else [0, 1])
    depth = {"in_channels": 4} if cfg.get("depth_channel") else {}  # 3-channel files stay as they were
    skip = {"proto_skip": True} if cfg.get("proto_skip") else {}  # files without the skip stay as they were
    return {
        **depth,
        **skip,
        "model_state": checkpoint["ema"],
        "variant": cfg["variant"],
        "scale": cfg.get("model_scale", "n"),
        "num_classes": len(classes),
        "classes": list(classes),
        "class_names": [CLASS_NAMES[c] for c in classes],
        "imgsz": int(cfg["imgsz"]),
        "train_config": cfg,
        "train_resolved": dict(res),
        "epochs": int(checkpoint["epoch"]),
        "wall_time_s": float(checkpoint["wall_time_s"]),
        "device": checkpoint.get("device", "unknown"),
        "metrics": dict(checkpoint.get("metrics") or {}),
        "sunkit_version": checkpoint.get("sunkit_version", sunkit.__version__),
        "git_revision": checkpoint.get("git_revision", "unknown"),
    }


def export_weights(checkpoint: str | Path, out_path: str | Path, *, max_mb: float = 12.0) -> Path:
    """Export a checkpoint's EMA weights in float16 with their metadata (a shippable weights file).

    Parameters
    ----------
    checkpoint : path
        ``last.pt`` or ``best.pt`` of a run.
    out_path : path
        Weights file to write (e.g. ``sunkit/weights/mbla-yolo.pt``).
    max_mb : float
        Refuse to leave a file larger than this (MiB).

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    ModelError
        The written file is larger than ``max_mb`` (it is removed).
    """
    payload = checkpoint_to_weights(checkpoint)
    state = payload.pop("model_state")
    path = save_weights(state, out_path, meta=payload)
    size_mb = path.stat().st_size / 2**20
    if size_mb > max_mb:
        path.unlink()
        raise ModelError(f"{path}: exported weights are {size_mb:.1f} MiB, over the {max_mb} MiB limit")
    return path
