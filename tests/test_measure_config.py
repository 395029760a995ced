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
