"""Anchor-wise ensemble of segmentation models that share one architecture.

Models of one variant, scale and input size predict on the same anchor grid, so they can be
averaged anchor by anchor inside one forward pass and the predictor, NMS and metrics stay as they
are. For ``K`` members with eval outputs ``(preds_k [B, 4 + nc + nm, A], proto_k [B, nm, h, w])``
the ensemble returns

- ``preds[:, :4 + nc]``: the mean of the members' decoded boxes and class scores;
- ``preds[:, 4 + nc:]``: the members' mask coefficients divided by ``K``, concatenated
  (``K * nm`` values per anchor);
- ``proto``: the members' prototypes concatenated along the channels (``K * nm``).

The mask logit of an anchor, ``coeffs @ proto``, is then the mean of the members' mask logits at that
anchor: the prototype bases of separately trained models differ, so averaging coefficients or
prototypes separately would not be.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from sunkit.errors import ModelError

__all__ = ["EnsembleSeg"]


class EnsembleSeg(nn.Module):
    """Mean of several segmentation models' eval outputs, anchor by anchor (module docstring).

    Parameters
    ----------
    models : sequence of nn.Module
        Two or more models whose eval forward returns ``(preds [B, 4 + nc + nm, A], proto [B, nm,
        h, w])`` with the same ``nc``, ``nm``, anchors and prototype size.
    """

    def __init__(self, models: Sequence[nn.Module]) -> None:
        super().__init__()
        if len(models) < 2:
            raise ModelError(f"an ensemble needs at least two models, got {len(models)}")
        self.members = nn.ModuleList(models)
        channels = {int(getattr(m, "in_channels", 3)) for m in models}
        if len(channels) != 1:
            raise ModelError(f"an ensemble's members must take the same input channels, got {sorted(channels)}")
        #: Input channels of every member: 3 (RGB) or 4 (RGB + depth, :mod:`sunkit.seg.depth_channel`).
        self.in_channels = channels.pop()

    def fuse(self) -> EnsembleSeg:
        """Fold each member's BatchNorm into its convolutions (members without ``fuse`` are kept)."""
        for m in self.members:
            if hasattr(m, "fuse"):
                m.fuse()
        return self

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Eval forward: ``(preds [B, 4 + nc + K nm, A], proto [B, K nm, h, w])`` (module docstring).

        Raises
        ------
        ModelError
            Called in training mode, or the members' outputs do not line up.
        """
        if self.training:
            raise ModelError("EnsembleSeg is for inference only: call .eval() first")
        outs = [m(x) for m in self.members]
        k = len(outs)
        nm = outs[0][1].shape[1]
        # plain ints: under the ONNX exporter's tracer a size is a tensor, and equal tensors hash apart
        shapes = {(tuple(int(d) for d in p.shape), tuple(int(d) for d in q.shape)) for p, q in outs}
        if len(shapes) != 1:
            raise ModelError(f"ensemble members disagree on their output shapes: {sorted(shapes)}")
        nb = outs[0][0].shape[1] - nm  # 4 + nc
        head = torch.stack([p[:, :nb] for p, _ in outs]).mean(0)
        coeffs = torch.cat([p[:, nb:] / k for p, _ in outs], 1)
        return torch.cat([head, coeffs], 1), torch.cat([q for _, q in outs], 1)
