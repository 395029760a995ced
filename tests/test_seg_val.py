"""validate(): a label-perfect stand-in model scores the ceiling, a blind one scores zero."""

import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from sunkit.errors import ValidationError
from sunkit.seg.val import batch_shapes, validate

sys.path.insert(0, str(Path(__file__).parent))
from seg_scenes import write_scene_set  # noqa: E402


class BoxFromImageModel(nn.Module):
    """Stand-in network that 'sees' the red (class 0) and green (class 1) regions of its input.

    One anchor per class with the bounding box of that colour, score ``score``; prototypes are the
    4x4-pooled colour indicators minus 1/2. With ``blind`` it predicts nothing.
    """

    def __init__(self, score=0.9, blind=False):
        super().__init__()
        self.score = score
        self.blind = blind
        self.dummy = nn.Parameter(torch.zeros(1))

    def forward(self, x):
        b, _, h, w = x.shape
        ind = (x > 0.5).float()
        proto = torch.zeros(b, 32, h // 4, w // 4)
        proto[:, :2] = 10 * (F.avg_pool2d(ind[:, :2], 4) - 0.5)
        preds = torch.zeros(b, 4 + 2 + 32, 2)
        for i in range(b):
            for c in range(2):
                on = ind[i, c] * (1 - ind[i, 2])  # grey padding (114/255 < 0.5) is never "on"
                ys, xs = torch.nonzero(on, as_tuple=True)
                if len(xs) == 0 or self.blind:
                    continue
                x1, y1, x2, y2 = xs.min(), ys.min(), xs.max() + 1, ys.max() + 1
                preds[i, :4, c] = torch.stack([(x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1]).float()
                preds[i, 4 + c, c] = self.score
                preds[i, 6 + c, c] = 1.0
        return preds, proto


def _write_set(root, n=3):
    return write_scene_set(root, n=n)


def test_batch_shapes_reference_padding():
    # 240x320 at imgsz 320: ceil(0.75 * 10 + 0.5) * 32 = 256, ceil(10 + 0.5) * 32 = 352
    assert batch_shapes(np.array([[240, 320]]), 320, 8) == [(256, 352)]
    assert batch_shapes(np.array([[320, 240]]), 320, 8) == [(352, 256)]


@pytest.mark.parametrize("rect", [True, False])
def test_validate_label_perfect_model_reaches_ceiling(tmp_path, rect):
    csv = _write_set(tmp_path / "d")
    out = validate(BoxFromImageModel(), csv, imgsz=128, batch=2, rect=rect)
    assert out["n_images"] == 3 and out["n_instances"] == 6  # the two band fragments are one instance
    assert out["box_map50"] == pytest.approx(0.995) and out["mask_map50"] == pytest.approx(0.995)
    assert out["mask_map_disc_edge"] > 0.9 and out["mask_P"] == pytest.approx(1.0)


def test_validate_blind_model_zero(tmp_path):
    csv = _write_set(tmp_path / "d")
    out = validate(BoxFromImageModel(blind=True), csv, imgsz=128)
    assert out["box_map50"] == 0.0 and out["mask_map"] == 0.0 and out["mask_R"] == 0.0


def test_validate_single_task_mapping_ignores_other_class(tmp_path):
    csv = _write_set(tmp_path / "d")

    class EdgeOnly(BoxFromImageModel):
        def forward(self, x):
            preds, proto = super().forward(x)
            keep = torch.cat([preds[:, :4], preds[:, 5:6], preds[:, 6:]], 1)[:, :, 1:]
            return keep, proto

    out = validate(EdgeOnly(), csv, imgsz=128, classes=[1])
    assert out["n_instances"] == 3 and "mask_map50_disc_surface" not in out
    assert out["mask_map50_disc_edge"] == pytest.approx(0.995)


def test_validate_restores_training_mode_and_real_model_runs(tmp_path):
    from sunkit.seg.model import build_model

    csv = _write_set(tmp_path / "d", n=2)
    torch.manual_seed(0)
    model = build_model("yolo11n-seg", num_classes=2).train()
    out = validate(model, csv, imgsz=64, max_images=1)
    assert model.training and out["n_images"] == 1
    assert all(np.isfinite(v) for v in out.values())


def test_validate_empty_split_raises(tmp_path):
    csv = _write_set(tmp_path / "d", n=1)
    with pytest.raises(ValidationError, match="no labelled rows with split 'test'"):
        validate(BoxFromImageModel(), csv, split="test")
