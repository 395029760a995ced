"""sunkit.measure.results: the ViewMeasurement record."""

from __future__ import annotations

from test_measure_helpers import front_head

from sunkit.measure import measure_view


def test_view_measurement_to_dict_has_contract_columns():
    d = measure_view(*front_head(), view="front").to_dict()
    for k in ("plant_id", "view", "diameter_mm", "thickness_mm", "n_points", "status", "error", "flags"):
        assert k in d
    assert "params" not in d
