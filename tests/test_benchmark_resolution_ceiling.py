"""benchmarks/seg_resolution_ceiling.py: the stand-in that outputs the ground truth, soft and hard."""

import sys
from pathlib import Path

import numpy as np
import torch

from sunkit.io import LabelInstance, read_color, read_samples
from sunkit.synth import generate_dataset

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def _square(cls: int, lo: float, hi: float) -> LabelInstance:
    return LabelInstance(cls, np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], dtype=np.float64))


def test_the_hard_stand_in_is_the_soft_one_thresholded_at_half_a_cell():
    from seg_resolution_ceiling import GroundTruthModel

    target = ([_square(1, 0.203, 0.611)], (64, 64))  # edges inside cells: partly covered cells
    logits = {}
    for hard in (False, True):
        model = GroundTruthModel(64, hard=hard)
        model.set_target(*target)
        _, proto = model(torch.zeros(1, 3, 64, 64))
        logits[hard] = proto[0, 1]
    soft, hard = logits[False], logits[True]
    assert set(torch.unique(hard).tolist()) == {-5.0, 5.0}
    assert ((soft > -5) & (soft < 5)).any()  # the soft one has partly covered cells
    assert torch.equal(hard > 0, soft >= 0)


def test_the_stand_in_predictor_runs_the_two_pass_zoom(tmp_path):
    from seg_resolution_ceiling import GroundTruthPredictor

    data = generate_dataset(tmp_path / "d", n_plants=1, seed=3, image_scale=0.5, progress=False).parent
    df = read_samples(data / "samples.csv")
    pred = GroundTruthPredictor(data / "samples.csv", 320, zoom=True, hard=True)
    for row in df.itertuples(index=False):
        res = pred.predict(read_color(row.color), view=row.view)
        assert len(res.scores) >= 1, row.view  # the zoom pass found its ground truth again
        assert 1 in set(res.classes.tolist()) or row.view == "front"
