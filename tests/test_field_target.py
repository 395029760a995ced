"""Field scenes end to end: with a neighbour's head in the image, the shipped model and
``PredictConfig(target="central")`` measure the plant the capture is of; the top-scoring detection
measures the neighbour (plant p0025 of the field tuning set, ``benchmarks/field.md``)."""

import pandas as pd
import pytest

from sunkit.batch.capture import measure_capture
from sunkit.seg.predict_config import PredictConfig
from sunkit.synth import generate_dataset


@pytest.fixture(scope="module")
def field_plant(tmp_path_factory):
    out = tmp_path_factory.mktemp("field")
    # plant 25 of `sunkit synth --profile field --seed 808` alone: a neighbour's head scores higher
    generate_dataset(out, n_plants=1, seed=808, profile="field", first_plant=24, progress=False)
    samples = pd.read_csv(out / "samples.csv", dtype=str)
    truth = pd.read_csv(out / "truth.csv", dtype={"plant_id": str})
    front = samples[samples["view"] == "front"].iloc[0]
    return out, front, float(truth["diameter_mm"].iloc[0])


def _front(out, row, target):
    return measure_capture(out / row["color"], out / row["depth"], out / row["intrinsics"], plant_id=row["plant_id"],
                           view="front", masks="model", predict=PredictConfig(target=target))


def test_the_central_head_is_measured_not_the_neighbour(field_plant):
    out, row, true_d = field_plant
    assert int(row["neighbours_visible"]) >= 1
    central = _front(out, row, "central")
    top = _front(out, row, "top")
    assert central.status == "ok" and central.n_heads >= 2 and top.n_heads == central.n_heads
    assert abs(central.diameter_mm / true_d - 1) < 0.03
    assert abs(top.diameter_mm / true_d - 1) > 0.15  # the neighbour's head, or both merged


@pytest.mark.parametrize("settings", [dict(centre_look=True), dict(join_same_head=True),
                                      dict(centre_look=True, join_same_head=True)])
def test_the_centre_look_and_the_own_head_zoom_measure_the_central_head(field_plant, settings):
    out, row, true_d = field_plant
    vm = measure_capture(out / row["color"], out / row["depth"], out / row["intrinsics"], plant_id=row["plant_id"],
                         view="front", masks="model", predict=PredictConfig(target="central", **settings))
    assert vm.status == "ok" and vm.n_heads >= 2
    assert abs(vm.diameter_mm / true_d - 1) < 0.03
