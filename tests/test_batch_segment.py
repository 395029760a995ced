"""sunkit.batch.segment: the manifest runner of ``sunkit segment``."""

import numpy as np
import pandas as pd
import pytest
from test_seg_predict import H, W, _predictor, _scene

from sunkit.batch.segment import segment_samples
from sunkit.errors import ValidationError
from sunkit.io import Capture, Intrinsics, read_labels, read_samples, write_capture


def test_segment_samples_writes_predictions_and_manifest(tmp_path):
    color, _, _ = _scene()
    data = tmp_path / "data"
    data.mkdir()
    intr = Intrinsics(width=W, height=H, fx=100.0, fy=100.0, cx=64.0, cy=48.0)
    depth = np.full((H, W), 500, np.uint16)
    rows = []
    for pid in ("p1", "p2"):
        write_capture(Capture(color, depth, intr), data / f"{pid}_c.png", data / f"{pid}_d.png", data / f"{pid}.json")
        rows.append({"plant_id": pid, "view": "front", "color": f"{pid}_c.png", "depth": f"{pid}_d.png",
                     "intrinsics": f"{pid}.json", "labels": "", "split": "test", "note": pid})
    rows.append({"plant_id": "p3", "view": "front", "color": "missing.png", "depth": "p1_d.png",
                 "intrinsics": "p1.json", "labels": "", "split": "test", "note": "x"})
    pd.DataFrame(rows).to_csv(data / "samples.csv", index=False)
    pred, _, _ = _predictor()
    out = segment_samples(data / "samples.csv", tmp_path / "seg", predictor=pred, progress=False)
    assert out == tmp_path / "seg" / "samples.csv"
    df = read_samples(out)
    assert df["color"].tolist()[:2] == [str(data / "p1_c.png"), str(data / "p2_c.png")]
    assert df["note"].tolist() == ["p1", "p2", "x"]
    labels = read_labels(df["labels"][0])
    assert [i.cls for i in labels] == [0, 1, 1] and labels[0].conf == pytest.approx(0.9)
    assert df["labels"][2] == "" and "missing.png" in df["segment_error"][2]
    assert (tmp_path / "seg" / "provenance.json").is_file()


def test_segment_samples_records_the_whole_predictor_config(tmp_path):
    import json

    from sunkit.seg.predict_config import PredictConfig

    color, _, _ = _scene()
    data = tmp_path / "data"
    data.mkdir()
    intr = Intrinsics(width=W, height=H, fx=100.0, fy=100.0, cx=64.0, cy=48.0)
    write_capture(Capture(color, np.full((H, W), 500, np.uint16), intr), data / "c.png", data / "d.png", data / "i.json")
    pd.DataFrame([{"plant_id": "p1", "view": "front", "color": "c.png", "depth": "d.png", "intrinsics": "i.json",
                   "labels": "", "split": "test"}]).to_csv(data / "samples.csv", index=False)
    pred, _, _ = _predictor()
    segment_samples(data / "samples.csv", tmp_path / "seg", predictor=pred, progress=False)
    params = json.loads((tmp_path / "seg" / "provenance.json").read_text())["parameters"]
    assert params == {**pred.config.to_dict(), "device": "cpu"}
    assert set(params) == {f for f in PredictConfig.__dataclass_fields__} | {"device"}
    with pytest.raises(ValidationError, match="out_dir must differ"):
        segment_samples(data / "samples.csv", data, predictor=pred, progress=False)


def _two_captures(tmp_path):
    color, _, _ = _scene()
    data = tmp_path / "data"
    data.mkdir()
    intr = Intrinsics(width=W, height=H, fx=100.0, fy=100.0, cx=64.0, cy=48.0)
    rows = []
    for pid in ("p1", "p2"):
        write_capture(Capture(color, np.full((H, W), 500, np.uint16), intr), data / f"{pid}_c.png",
                      data / f"{pid}_d.png", data / f"{pid}.json")
        rows.append({"plant_id": pid, "view": "front", "color": f"{pid}_c.png", "depth": f"{pid}_d.png",
                     "intrinsics": f"{pid}.json", "labels": "", "split": "test"})
    pd.DataFrame(rows).to_csv(data / "samples.csv", index=False)
    return data / "samples.csv"


class _Counting:
    """A predictor that counts its calls (and can fail after some)."""

    def __init__(self, inner, fail_after=None):
        self.inner, self.calls, self.fail_after = inner, 0, fail_after
        self.config, self.device = inner.config, inner.device

    def predict(self, color, *, view=None):
        if self.fail_after is not None and self.calls >= self.fail_after:
            raise KeyboardInterrupt  # the run is killed here
        self.calls += 1
        return self.inner.predict(color, view=view)


def test_segment_resume_runs_only_what_is_missing_and_writes_the_same_bytes(tmp_path):
    # the same shard machinery as `sunkit measure --resume`
    csv = _two_captures(tmp_path)
    pred, _, _ = _predictor()
    segment_samples(csv, tmp_path / "whole", predictor=pred, progress=False)
    killed = _Counting(pred, fail_after=1)
    with pytest.raises(KeyboardInterrupt):
        segment_samples(csv, tmp_path / "resumed", predictor=killed, progress=False)
    assert not (tmp_path / "resumed" / "samples.csv").exists()
    again = _Counting(pred)
    segment_samples(csv, tmp_path / "resumed", predictor=again, resume=True, progress=False)
    assert again.calls == 1  # the first capture's shard was kept
    a = (tmp_path / "whole" / "samples.csv").read_text().replace("whole", "X")
    b = (tmp_path / "resumed" / "samples.csv").read_text().replace("resumed", "X")
    assert a == b
    for name in ("p1_c.txt", "p2_c.txt"):
        assert (tmp_path / "whole" / name).read_bytes() == (tmp_path / "resumed" / name).read_bytes()
    fresh = _Counting(pred)
    segment_samples(csv, tmp_path / "resumed", predictor=fresh, progress=False)  # no resume: all again
    assert fresh.calls == 2
