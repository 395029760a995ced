"""sunkit.stats.intervals: interval construction, edge rule and resolution."""

import math

import numpy as np
import pytest

from sunkit.errors import ValidationError
from sunkit.stats import (
    DEFAULT_INTERVALS,
    Interval,
    assign_intervals,
    make_intervals,
    parse_intervals,
    resolve_intervals,
)


def test_make_intervals_labels():
    assert [iv.label for iv in make_intervals((28, 40))] == ["<28", "28-40", ">40"]


def test_default_intervals_match_contract():
    assert {t: [iv.label for iv in v] for t, v in DEFAULT_INTERVALS.items()} == {
        "diameter": ["<170", "170-220", ">220"],
        "thickness": ["<28", "28-40", ">40"],
    }


def test_assign_intervals_edges_go_to_inner_interval():
    labels = assign_intervals([169.999, 170.0, 220.0, 220.001], make_intervals((170, 220)))
    assert labels.tolist() == ["<170", "170-220", "170-220", ">220"]


def test_assign_intervals_inner_edge_goes_up():
    labels = assign_intervals([10.0, 20.0, 30.0], make_intervals((10, 20, 30)))
    assert labels.tolist() == ["10-20", "20-30", "20-30"]


def test_assign_intervals_nan_is_unassigned():
    assert assign_intervals([np.nan], make_intervals((1,))).tolist() == [""]


def test_make_intervals_single_edge_label_says_inclusive():
    ivs = make_intervals((5,))
    assert [iv.label for iv in ivs] == ["<5", ">=5"] and ivs[1].contains(5.0)


def test_make_intervals_partition_covers_every_value():
    rng = np.random.default_rng(3)
    values = np.concatenate([rng.uniform(0, 100, 500), [10.0, 25.0, 60.0]])
    ivs = make_intervals((10, 25, 60))
    hits = np.sum([iv.contains(values) for iv in ivs], axis=0)
    assert np.all(hits == 1)


def test_make_intervals_unsorted_raises():
    with pytest.raises(ValidationError, match="increasing"):
        make_intervals((220, 170))


def test_make_intervals_empty_raises():
    with pytest.raises(ValidationError, match="at least one edge"):
        make_intervals(())


def test_interval_low_not_below_high_raises():
    with pytest.raises(ValidationError, match="low_mm < high_mm"):
        Interval("bad", 5.0, 5.0)


def test_resolve_intervals_edges_override_one_trait():
    ivs = resolve_intervals({"diameter": [150, 200]})
    assert [iv.label for iv in ivs["diameter"]] == ["<150", "150-200", ">200"]
    assert ivs["thickness"] == DEFAULT_INTERVALS["thickness"]


def test_resolve_intervals_accepts_interval_objects():
    custom = (Interval("small", -math.inf, 100.0), Interval("large", 100.0, math.inf))
    assert resolve_intervals({"diameter": custom})["diameter"] == custom


def test_resolve_intervals_non_mapping_raises():
    with pytest.raises(ValidationError, match="mapping"):
        resolve_intervals([170, 220])


def test_parse_intervals_two_traits():
    ivs = parse_intervals("diameter=150,200; thickness=30")
    assert [iv.label for iv in ivs["diameter"]] == ["<150", "150-200", ">200"]
    assert [iv.label for iv in ivs["thickness"]] == ["<30", ">=30"]


def test_parse_intervals_empty_edges_means_overall_only():
    assert parse_intervals("diameter=")["diameter"] == ()


def test_parse_intervals_bad_number_raises():
    with pytest.raises(ValidationError, match="numbers"):
        parse_intervals("diameter=17cm")
