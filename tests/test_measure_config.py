"""sunkit.measure.config: MeasureConfig checks and its YAML round trip."""

from __future__ import annotations

import pytest

from sunkit.errors import ValidationError
from sunkit.measure import MeasureConfig, load_config, save_config


def test_measure_config_yaml_round_trip(tmp_path):
    cfg = MeasureConfig(sector_deg=3.0, diameter_method="hull")
    save_config(tmp_path / "m.yaml", cfg)
    assert load_config(tmp_path / "m.yaml") == cfg
    with pytest.raises(ValidationError, match="diameter_method"):
        MeasureConfig(diameter_method="median")


def test_measure_config_rejects_negative_min_curve_points():
    with pytest.raises(ValidationError, match="min_curve_points"):
        MeasureConfig(min_curve_points=-1)


def test_for_masks_gives_each_mask_source_its_defaults(tmp_path):
    from sunkit.measure.config import load_config

    model = MeasureConfig.for_masks("model")
    # a model's masks: the class defaults but for the boundary constants of the uncertainty budget
    assert model.replace(u_edge_disc_px=MeasureConfig().u_edge_disc_px,
                         u_edge_band_px=MeasureConfig().u_edge_band_px) == MeasureConfig()
    labels = MeasureConfig.for_masks("labels")
    assert model.u_edge_disc_px > labels.u_edge_disc_px and model.u_edge_band_px > labels.u_edge_band_px
    assert labels.disc_axis_sparse and not MeasureConfig().disc_axis_sparse
    assert MeasureConfig.for_masks("labels", erode_px=1).erode_px == 1
    with pytest.raises(ValidationError, match="for_masks"):
        MeasureConfig.for_masks("oracle")
    path = tmp_path / "c.yaml"
    path.write_text("erode_px: 1\ndiameter_range_mm: [40, 300]\n")
    assert load_config(path, masks="labels") == MeasureConfig.for_masks("labels", erode_px=1,
                                                                          diameter_range_mm=(40.0, 300.0))
    assert load_config(path, masks="model") == MeasureConfig.for_masks("model", erode_px=1,
                                                                         diameter_range_mm=(40.0, 300.0))
    path.write_text("disc_axis_sparse: false\n")
    assert not load_config(path, masks="labels").disc_axis_sparse
    path.write_text("no_such_field: 1\n")
    with pytest.raises(ValidationError, match="unknown key"):
        load_config(path, masks="labels")
