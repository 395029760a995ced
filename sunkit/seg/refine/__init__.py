"""Second-stage disc-edge refiner on the zoom crop (a sunkit addition; not in the paper).

The rim thickness is the extent of the disc-edge mask, and the MBLA-YOLO edge mask is its weak
point: it counts petals or the back of the head as band, and it misses band seen between petals
(``benchmarks/segmentation.md``). :class:`EdgeRefiner` is a small U-Net that looks again at the
zoom crop of :class:`sunkit.seg.predict.Predictor` at a finer grid than the prototypes and
corrects the model's edge probabilities:

- input ``[B, 5, R, R]``: the crop's RGB scaled to [0, 1], then the model's disc-surface and
  disc-edge mask probabilities (flip-fused, 0 outside each box), all resized to ``R x R``;
- output ``[B, 1, R, R]``: edge logits, the logit of the model's edge probability (clipped to
  [0.02, 0.98]) plus a learned correction (the last layer starts at zero, so an untrained refiner
  returns the model's mask at probability 0.5).

It is trained by *stacking*: on scenes the segmentation model never saw, on the model's own
probabilities (:func:`build_cache`), so it learns to correct the model's errors on new data and not
the cleaner output the model gives on its training images. In :meth:`EdgeRefiner.apply` the refined
probability, resized back to the crop, replaces the mask of the best disc-edge detection (its
score stays the model's). Everything else of the prediction is unchanged.

Measured (``benchmarks/segmentation.md``): a refiner trained for overlap raises the benchmark card's
disc-edge mask mAP50 from 0.418 to 0.555 but the end-to-end thickness MAPE from 15.1 % to 19.1 %,
because it adds band pixels at the outer boundary that the band measurement reads; one trained for
precision (``fp_weight=0.75``) leaves the held-out thickness error about where it was. Neither passed
the rule fixed in advance, so none is shipped (no :data:`sunkit.seg.weights.DEFAULT_REFINER` file)
and the refiner is an opt-in.

Modules: :mod:`~sunkit.seg.refine.model` (the network, its input, its file),
:mod:`~sunkit.seg.refine.cache` (training data from a predictor), :mod:`~sunkit.seg.refine.training`
(the training loop). Command line::

    sunkit refine cache SAMPLES_CSV --out CACHE.npz [--weights W] [--size 192]
    sunkit refine train CACHE.npz --out REFINER.pt [--epochs 30] [--threads 2]
"""

from __future__ import annotations

from sunkit.seg.refine.cache import build_cache
from sunkit.seg.refine.model import EDGE, SURFACE, EdgeRefiner, load_refiner, refiner_input, save_refiner
from sunkit.seg.refine.training import train_refiner

__all__ = [
    "EDGE",
    "SURFACE",
    "EdgeRefiner",
    "build_cache",
    "load_refiner",
    "refiner_input",
    "save_refiner",
    "train_refiner",
]
