"""The ONNX Runtime inference backend of the predictor (``PredictConfig.backend="onnx"``).

torch stays the training and reference path; for inference, the same BatchNorm-folded model runs
about twice as fast under ONNX Runtime on a CPU (``benchmarks/speed.md``). :func:`onnx_model_for`
exports a weights file once to an ONNX graph with dynamic batch, height and width (the TorchScript
exporter: about 4 s; the ``torch.export`` exporter that :func:`sunkit.seg.export.export_onnx` uses
for fixed-shape edge-device files takes minutes with dynamic shapes), caches it by the weights
file's SHA-256 and the code's export format, and wraps an ONNX Runtime session in
:class:`OnnxSegModel`, which the :class:`~sunkit.seg.predict.Predictor` calls like the torch model.

The cache (:func:`onnx_cache_dir`): ``$SUNKIT_ONNX_CACHE`` when set, else a ``.onnx-cache`` folder
beside the weights file when it can be written, else ``~/.cache/sunkit/onnx``. A file is written
under a temporary name and renamed, so parallel workers that export at once never read half a
file. Whether the backend's masks match torch's is measured on the benchmark card by
``benchmarks/onnx_backend_parity.py``.
"""

from __future__ import annotations

import copy
import json
import logging
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from sunkit.errors import ModelError
from sunkit.provenance import hash_file

__all__ = [
    "EXPORT_FORMAT",
    "OnnxSegModel",
    "cached_onnx_model",
    "export_inference_onnx",
    "onnx_cache_dir",
    "onnx_model_for",
]

logger = logging.getLogger(__name__)

#: Version of the exported graph's layout; part of every cached file's name, so a change of the
#: export code never reuses an old file.
EXPORT_FORMAT = "dyn1"


def export_inference_onnx(model, path: str | os.PathLike[str], *, opset: int = 18) -> Path:
    """Export an eval-mode segmentation model to ONNX with dynamic batch, height and width.

    Parameters
    ----------
    model : nn.Module
        Eval forward ``[B, C, h, w] -> (preds [B, 4+nc+32, A], proto [B, 32, h/4, w/4])`` (``C`` its
        ``in_channels``: 3, or 4 for an RGB + depth model), ``h`` and
        ``w`` multiples of 32; copied, not modified (BatchNorm is folded in the copy).
    path : path
        Output ``.onnx`` file; written under a temporary name in its folder, then renamed.
    opset : int
        ONNX opset.

    Returns
    -------
    Path
        The written file.
    """
    import torch  # the export needs the torch model; loading a cached export does not

    from sunkit.seg.export import DecodedOutputs

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    m = copy.deepcopy(model).float().cpu().eval()
    if hasattr(m, "fuse"):
        m.fuse()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=".onnx.part", dir=path.parent)
    os.close(fd)
    try:
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation and tracer chatter
            torch.onnx.export(
                DecodedOutputs(m).eval(), (torch.zeros(1, getattr(m, "in_channels", 3), 64, 64),), tmp, input_names=["images"],
                output_names=["preds", "proto"], opset_version=opset, dynamo=False,
                dynamic_axes={"images": {0: "batch", 2: "height", 3: "width"},
                              "preds": {0: "batch", 2: "anchors"},
                              "proto": {0: "batch", 2: "proto_h", 3: "proto_w"}},
            )
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide a shared cache from other users
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def onnx_cache_dir(weights: str | os.PathLike[str]) -> Path:
    """Folder of the cached ONNX exports of ``weights`` (module docstring: env, beside, home)."""
    env = os.environ.get("SUNKIT_ONNX_CACHE")
    if env:
        return Path(env)
    beside = Path(weights).resolve().parent / ".onnx-cache"
    try:
        beside.mkdir(exist_ok=True)
        if os.access(beside, os.W_OK):
            return beside
    except OSError:
        pass
    return Path.home() / ".cache" / "sunkit" / "onnx"


class OnnxSegModel:
    """An ONNX Runtime session called like the eval-mode torch model.

    Parameters
    ----------
    path : path
        ONNX file of :func:`export_inference_onnx`.
    threads : int or None
        Intra-op threads; None: :func:`sunkit.seg.threads.default_intra_op_threads` (what the process
        was given).

    Attributes
    ----------
    path : Path
        The ONNX file.
    threads : int
        Intra-op threads of the session.
    takes_numpy : bool
        True: the predictor calls it with arrays (no torch).
    """

    takes_numpy = True

    def __init__(self, path: str | os.PathLike[str], *, threads: int | None = None) -> None:
        import onnxruntime as ort

        from sunkit.seg.threads import default_intra_op_threads

        self.path = Path(path)
        self.threads = int(threads or default_intra_op_threads())
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = self.threads
        opts.inter_op_num_threads = 1
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.log_severity_level = 3
        try:
            self.session = ort.InferenceSession(str(self.path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own types for a bad file
            raise ModelError(f"{self.path}: ONNX Runtime cannot load it ({exc})") from None

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``x`` ``[B, 3, h, w]`` float32 in [0, 1] -> ``(preds [B, 4+nc+32, A], proto [B, 32, h/4, w/4])``,
        float32 arrays."""
        preds, proto = self.session.run(None, {"images": np.ascontiguousarray(x, np.float32)})
        return preds, proto

    def to(self, device) -> OnnxSegModel:
        """Only the CPU is supported (the session's provider); returns self."""
        if str(device).split(":")[0] != "cpu":
            raise ModelError(f"backend onnx: runs on the CPU only, got device {device!r}; use backend torch")
        return self

    def eval(self) -> OnnxSegModel:
        """Inference only; returns self (for the predictor's ``model.eval()``)."""
        return self


def _cache_paths(weights: str | os.PathLike[str]) -> tuple[Path, Path]:
    """The cached export of ``weights`` and its JSON of predictor settings."""
    sha = hash_file(weights)
    path = onnx_cache_dir(weights) / f"{Path(weights).stem}-{sha[:16]}-{EXPORT_FORMAT}.onnx"
    return path, path.with_suffix(".json")


def cached_onnx_model(weights: str | os.PathLike[str], *, threads: int | None = None
                      ) -> tuple[OnnxSegModel, dict[str, Any]] | None:
    """The ONNX Runtime model of a weights file from the cache alone (no torch), when it is there.

    Parameters
    ----------
    weights : path
        The weights file.
    threads : int or None
        Intra-op threads (:class:`OnnxSegModel`).

    Returns
    -------
    (OnnxSegModel, dict) or None
        The model and the settings :func:`onnx_model_for` stored with it (``imgsz``, ``classes``,
        ``zoom``, ``weights_sha256``); None when the export or its settings file is missing or
        unreadable (then :func:`onnx_model_for` writes them).
    """
    path, info_path = _cache_paths(weights)
    if not (path.is_file() and info_path.is_file()):
        return None
    try:
        info = json.loads(info_path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(info, dict) or not {"imgsz", "classes", "zoom"} <= info.keys():
        return None
    return OnnxSegModel(path, threads=threads), info


def onnx_model_for(weights: str | os.PathLike[str], model, *, info: dict[str, Any] | None = None,
                   threads: int | None = None) -> OnnxSegModel:
    """The ONNX Runtime model of a weights file: its cached export, written first when missing.

    Parameters
    ----------
    weights : path
        The weights file ``model`` was loaded from (its SHA-256 names the cached export).
    model : torch.nn.Module
        The loaded torch model (exported only when the cache has no file for these weights).
    info : dict, optional
        The predictor settings read from the weights file (``imgsz``, ``classes``, ``zoom``): written
        beside the export, so that :func:`cached_onnx_model` can load it without torch.
    threads : int or None
        Intra-op threads (:class:`OnnxSegModel`).

    Returns
    -------
    OnnxSegModel
    """
    path, info_path = _cache_paths(weights)
    if not path.is_file():
        logger.info("exporting %s to %s (once per weights file)", weights, path)
        export_inference_onnx(model, path)
    if info is not None and not info_path.is_file():
        payload = dict(info, weights_sha256=hash_file(weights), format=EXPORT_FORMAT)
        fd, tmp = tempfile.mkstemp(prefix=f".{info_path.stem}-", suffix=".json.part", dir=info_path.parent)
        with os.fdopen(fd, "w") as fh:
            json.dump(payload, fh, indent=1, sort_keys=True)
        os.chmod(tmp, 0o644)
        os.replace(tmp, info_path)
    return OnnxSegModel(path, threads=threads)
