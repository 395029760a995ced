"""The predictor's forward through a torch model: a float32 array in, two float32 arrays out.

:class:`~sunkit.seg.predict.Predictor` calls :func:`torch_forward` for any model that does not take
numpy arrays itself (a :class:`~sunkit.seg.model.SegModel`, an ensemble, a test's stand-in); only
this module of the inference path imports torch.
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["torch_forward"]


@torch.inference_mode()
def torch_forward(model: torch.nn.Module, x: np.ndarray, device: str = "cpu"):
    """Run an eval-mode segmentation model on a letterboxed batch.

    Parameters
    ----------
    model : torch.nn.Module
        Eval forward ``[B, 3, h, w] -> (preds [B, 4+nc+32, A], proto [B, 32, h/4, w/4])``.
    x : (B, 3, h, w) float32 array
        The batch, values in [0, 1].
    device : str
        Torch device of the model.

    Returns
    -------
    tuple
        The model's outputs as float32 numpy arrays when they are two tensors (else as returned, for
        the predictor's check to name).
    """
    out = model(torch.from_numpy(x).to(device))
    if isinstance(out, tuple | list) and len(out) == 2 and all(isinstance(o, torch.Tensor) for o in out):
        return tuple(o.detach().float().cpu().numpy() for o in out)
    return out
