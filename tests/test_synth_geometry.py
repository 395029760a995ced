"""Geometry of the synthetic head: the written truth is what the mesh measures."""

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.distance import pdist

from sunkit.synth.head import build_head, sample_head
from sunkit.synth.profiles import get_profile
from sunkit.synth.scene import PART_NAMES
from sunkit.synth.writer import generate_dataset, synthesize_plant


def _boundary_vertices(triangles: np.ndarray) -> np.ndarray:
    """Indices of vertices on edges used by exactly one triangle (found from the topology alone)."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    e = np.sort(e, axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    return np.unique(uniq[counts == 1])


def _measure_plant(plant):
    disc = plant.parts[PART_NAMES.index("disc")]
    band = plant.parts[PART_NAMES.index("band")]
    b = _boundary_vertices(disc.triangles)
    diameter = pdist(disc.vertices[b]).max()
    h = band.vertices @ plant.axis
    return diameter, h.max() - h.min()


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth_truth")
    generate_dataset(out, n_plants=3, seed=11, camera="d435", progress=False, image_scale=0.15)
    return out


def test_generate_dataset_truth_matches_mesh_measurement(tiny_dataset):
    truth = pd.read_csv(tiny_dataset / "truth.csv", dtype={"plant_id": str})
    for i, row in truth.iterrows():
        sp = synthesize_plant(11, i, camera="d435", image_scale=0.15)
        diameter, thickness = _measure_plant(sp.plant)
        assert row.plant_id == sp.plant_id
        assert diameter == pytest.approx(row.diameter_mm, abs=1e-6)
        assert thickness == pytest.approx(row.thickness_mm, abs=1e-6)


def test_build_head_disc_outline_lies_in_rim_plane():
    prof = get_profile("default")
    p = sample_head(np.random.default_rng(3), prof)
    disc = build_head(p, np.random.default_rng(4), prof)[0]
    b = _boundary_vertices(disc.triangles)
    assert np.abs(disc.vertices[b, 2]).max() == 0.0
    # the band starts at the outline: its top ring is the disc boundary
    band = build_head(p, np.random.default_rng(4), prof)[1]
    assert band.vertices[:, 2].max() == 0.0 and band.vertices[:, 2].min() == -p.thickness_mm


def test_sample_head_ranges_follow_profile():
    prof = get_profile("default")
    heads = [sample_head(np.random.default_rng(s), prof) for s in range(300)]
    d = np.array([h.diameter_mm for h in heads])
    t = np.array([h.thickness_mm for h in heads])
    r = np.array([h.axis_ratio for h in heads])
    assert d.min() >= 100 and d.max() <= 300 and t.min() >= 10 and t.max() <= 65
    assert r.min() >= 0.93 and r.max() <= 1.0
    # thickness is related to, but not tied to, the diameter
    corr = np.corrcoef(d, t)[0, 1]
    assert 0.1 < corr < 0.8


def test_sample_head_dome_can_be_concave_or_convex():
    prof = get_profile("default")
    dome = np.array([sample_head(np.random.default_rng(s), prof).dome_mm for s in range(200)])
    assert (dome < 0).any() and (dome > 0).any()
