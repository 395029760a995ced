"""sunkit.synth field profile: neighbouring heads and leaves in front, only the target labelled."""

from dataclasses import asdict

import numpy as np
import pandas as pd
import pytest

from sunkit.io import rasterize_labels, read_labels, read_samples
from sunkit.synth import generate_dataset
from sunkit.synth.field import OCCLUDER_PART, field_part_names, outline_hidden
from sunkit.synth.head import N_SECTORS
from sunkit.synth.mesh import Part
from sunkit.synth.profiles import FIELD_KEYS, PROFILES, get_profile
from sunkit.synth.render import BAND_ID, DISC_ID
from sunkit.synth.scene import HEAD_PARTS, PART_NAMES
from sunkit.synth.writer import plant_scene, synthesize_plant

SCALE = 0.25
FIELD_COLUMNS = ["neighbours_visible", "neighbours_nearer", "occluder", "outline_hidden_frac"]


def _first_with_occluder(seed, n=12):
    for i in range(n):
        if plant_scene(seed, i, profile="field", image_scale=SCALE).plant.occluder_view is not None:
            return i
    raise AssertionError(f"no field scene of seed {seed} among {n} plants has a leaf in front")


@pytest.fixture(scope="module")
def field_and_default(tmp_path_factory):
    out = {}
    for prof in ("field", "default"):
        out[prof] = tmp_path_factory.mktemp(f"synth_{prof}")
        generate_dataset(out[prof], n_plants=2, seed=11, profile=prof, progress=False, image_scale=SCALE)
    return out


def test_field_profile_is_the_default_ranges_plus_the_field_scene():
    field, default = asdict(get_profile("field")), asdict(get_profile("default"))
    assert {k for k in field if field[k] != default[k]} == {"name", *FIELD_KEYS}
    for name in ("default", "easy", "hard"):
        prof = PROFILES[name]
        assert not prof.field_scene
        assert not set(FIELD_KEYS) & set(prof.to_dict())  # synth_params.json as without the field scene
    assert get_profile("field").field_scene and set(FIELD_KEYS) <= set(get_profile("field").to_dict())


def test_default_scene_has_only_the_base_parts():
    plant = plant_scene(11, 0, image_scale=SCALE).plant
    assert [p.name for p in plant.parts] == list(PART_NAMES)
    assert plant.neighbours == () and plant.occluder_view is None


def test_field_scene_appends_neighbour_heads_after_the_target_parts():
    plant = plant_scene(11, 0, profile="field", image_scale=SCALE).plant
    default = plant_scene(11, 0, image_scale=SCALE).plant
    names = [p.name for p in plant.parts]
    assert names[: len(PART_NAMES)] == list(PART_NAMES)
    assert tuple(names[len(PART_NAMES):]) == field_part_names(len(plant.neighbours), plant.occluder_view is not None)
    assert len(plant.neighbours) >= 1
    # the target plant is that of the default profile (the field scene has its own random stream)
    for a, b in zip(plant.parts[: len(PART_NAMES)], default.parts, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
    for j, nb in enumerate(plant.neighbours, 1):
        head = plant.parts[nb.first_part: nb.first_part + len(HEAD_PARTS)]
        assert [p.name for p in head] == [f"neighbour{j}_{k}" for k in HEAD_PARTS]
        # rendered like a real head: the target's materials, their own floret field
        assert [p.material for p in head] == [p.material for p in plant.parts[: len(HEAD_PARTS)]]
        assert list(nb.part_ids) == list(range(nb.first_part, nb.first_part + 5))
        assert np.linalg.norm(nb.centre_mm) > nb.head.a_mm + plant.head.a_mm  # apart from the target


def test_neighbour_heads_are_rendered_but_not_labelled(field_and_default):
    # (a): plants 1-2 of seed 11 show neighbour discs; the label files hold the target only
    folder = field_and_default["field"]
    df = read_samples(folder / "samples.csv")
    seen = 0
    for i in range(2):
        sp = synthesize_plant(11, i, profile="field", image_scale=SCALE)
        for v in sp.views:
            gid = v.render.geometry_id
            nb_disc = np.isin(gid, [nb.first_part for nb in sp.plant.neighbours])
            nb_head = np.isin(gid, [k for nb in sp.plant.neighbours for k in nb.part_ids])
            row = df[(df.plant_id == sp.plant_id) & (df.view == v.view)].iloc[0]
            labels = rasterize_labels(read_labels(row.labels, num_classes=2), *gid.shape)
            assert not (v.render.masks() & nb_head).any()
            np.testing.assert_array_equal(v.render.masks(), np.stack([gid == DISC_ID, gid == BAND_ID]))
            # polygons follow the target's mask: at most their outline pixels touch a neighbour
            assert (labels.any(0) & nb_head).sum() <= 0.05 * max(nb_head.sum(), 1) + 10
            assert int(row.neighbours_visible) <= len(sp.plant.neighbours)
            seen += int(nb_disc.sum() >= 20)
    assert seen >= 1


def test_leaf_in_front_hides_part_of_the_target_disc():
    # (b): the field scene's target and cameras are the default profile's, so the default render is
    # the same view without neighbours and leaf
    for seed in (23, 5, 8):
        i = _first_with_occluder(seed)
        field = synthesize_plant(seed, i, profile="field", image_scale=SCALE)
        plain = synthesize_plant(seed, i, image_scale=SCALE)
        occ = field.plant.part_index(OCCLUDER_PART)
        for fv, pv in zip(field.views, plain.views, strict=True):
            f_disc, p_disc = fv.render.masks()[0], pv.render.masks()[0]
            assert (f_disc & ~p_disc).sum() <= 2  # extra geometry only hides labelled pixels
            if fv.view == field.plant.occluder_view:
                assert fv.field["occluder"] == 1
                hidden = p_disc & (fv.render.geometry_id == occ)
                if hidden.any():
                    assert f_disc.sum() < p_disc.sum()
                    return
    raise AssertionError("no leaf in front of the target disc hid a labelled pixel")


def test_neighbours_and_leaf_hide_at_most_a_third_of_the_outline():
    prof = get_profile("field")
    for i in range(4):
        scene = plant_scene(5, i, profile="field", image_scale=SCALE)
        plant = scene.plant
        extra = plant.parts[len(PART_NAMES):]
        if not extra:
            continue
        mesh = Part.concatenate("all", extra)
        outline = plant.parts[0].vertices[-N_SECTORS:]
        for pose in scene.poses:
            share = outline_hidden(pose.C, outline, mesh.vertices, mesh.triangles).mean()
            assert share <= prof.max_hidden_frac + 1e-9


def test_field_truth_is_the_target_heads(field_and_default):
    # (d): truth and calliper readings are those of the same plants without the field scene
    f, d = field_and_default["field"], field_and_default["default"]
    assert (f / "truth.csv").read_bytes() == (d / "truth.csv").read_bytes()
    assert (f / "measurements.csv").read_bytes() == (d / "measurements.csv").read_bytes()
    fs, ds = read_samples(f / "samples.csv"), read_samples(d / "samples.csv")  # extra columns are kept
    assert list(fs.columns) == list(ds.columns) + FIELD_COLUMNS
    fs, ds = pd.read_csv(f / "samples.csv"), pd.read_csv(d / "samples.csv")
    assert set(fs.occluder) <= {0, 1} and fs.outline_hidden_frac.between(0, 1).all()
    assert (fs.disc_px <= ds.disc_px + 2).all()  # neighbours and leaves only hide the target


def test_field_scene_is_deterministic():
    a = plant_scene(8, 1, profile="field", image_scale=SCALE).plant
    b = plant_scene(8, 1, profile="field", image_scale=SCALE).plant
    assert [p.name for p in a.parts] == [p.name for p in b.parts]
    for pa, pb in zip(a.parts, b.parts, strict=True):
        np.testing.assert_array_equal(pa.vertices, pb.vertices)
