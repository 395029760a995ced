import numpy as np
import pytest

from sunkit.errors import DataFileError, LabelError
from sunkit.io import (
    LabelInstance,
    mask_outlines_px,
    merge_fragments,
    outline_masks,
    polygons_from_mask,
    rasterize_labels,
    read_labels,
    write_labels,
)


def test_read_labels_ground_truth_and_prediction_lines(tmp_path):
    p = tmp_path / "l.txt"
    p.write_text("0 0.1 0.1 0.5 0.1 0.5 0.5\n1 0.2 0.2 0.3 0.2 0.3 0.3 0.87\n")
    a, b = read_labels(p)
    assert a.cls == 0 and a.conf is None and a.polygon.shape == (3, 2)
    assert b.cls == 1 and b.conf == pytest.approx(0.87)


def test_read_labels_empty_file_means_no_instance(tmp_path):
    p = tmp_path / "l.txt"
    p.write_text("")
    assert read_labels(p) == []


def test_read_labels_out_of_range_coordinate_names_line(tmp_path):
    p = tmp_path / "l.txt"
    p.write_text("0 0.1 0.1 0.5 0.1 0.5 0.5\n0 0.1 1.3 0.5 0.1 0.5 0.5\n")
    with pytest.raises(LabelError, match=r"l\.txt, line 2: coordinate 1\.3 outside \[0, 1\]"):
        read_labels(p)


def test_read_labels_garbage_names_line(tmp_path):
    p = tmp_path / "l.txt"
    p.write_text("0 0.1 abc 0.5 0.1 0.5 0.5\n")
    with pytest.raises(LabelError, match=r"line 1: coordinates must be numbers"):
        read_labels(p)


def test_read_labels_too_few_points(tmp_path):
    p = tmp_path / "l.txt"
    p.write_text("0 0.1 0.1 0.5 0.1\n")
    with pytest.raises(LabelError, match="at least 3 points"):
        read_labels(p)


def test_read_labels_odd_count_with_bad_confidence(tmp_path):
    p = tmp_path / "l.txt"
    p.write_text("0 0.1 0.1 0.5 0.1 0.5 0.5 7\n")
    with pytest.raises(LabelError, match=r"confidence must be in \[0, 1\], got 7"):
        read_labels(p)


def test_read_labels_class_out_of_range(tmp_path):
    p = tmp_path / "l.txt"
    p.write_text("3 0.1 0.1 0.5 0.1 0.5 0.5\n")
    with pytest.raises(LabelError, match="class 3 out of range"):
        read_labels(p, num_classes=2)


def test_read_labels_missing_file(tmp_path):
    with pytest.raises(DataFileError, match="label file not found"):
        read_labels(tmp_path / "none.txt")


def test_write_read_labels_roundtrip(tmp_path):
    inst = [LabelInstance(1, np.array([[0.1, 0.2], [0.3, 0.2], [0.3, 0.4]]), conf=0.5)]
    write_labels(tmp_path / "l.txt", inst)
    (back,) = read_labels(tmp_path / "l.txt")
    assert back.cls == 1 and back.conf == 0.5
    assert np.allclose(back.polygon, inst[0].polygon)


def test_polygons_from_mask_rasterize_roundtrip_exact_for_rectangle():
    m = np.zeros((50, 60), bool)
    m[10:30, 5:40] = True
    polys = polygons_from_mask(m)
    out = rasterize_labels([LabelInstance(0, p) for p in polys], 50, 60)
    assert np.array_equal(out[0], m)
    assert not out[1].any()


def test_polygons_from_mask_follows_pixel_edges():
    m = np.zeros((40, 40), bool)
    m[10:20, 10:30] = True
    (p,) = polygons_from_mask(m, upsample=4)
    px = p * 40
    assert px[:, 0].min() == pytest.approx(10.125) and px[:, 0].max() == pytest.approx(29.875)


def test_polygons_from_mask_disc_area_close():
    yy, xx = np.mgrid[:200, :200]
    m = (xx - 100.0) ** 2 + (yy - 100.0) ** 2 <= 60.0**2
    out = rasterize_labels([LabelInstance(0, p) for p in polygons_from_mask(m)], 200, 200)
    assert abs(int(out[0].sum()) - int(m.sum())) / m.sum() < 0.01


def test_rasterize_labels_merges_fragments_of_one_class():
    a = LabelInstance(1, np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.5], [0.0, 0.5]]))
    b = LabelInstance(1, np.array([[0.5, 0.5], [1.0, 0.5], [1.0, 1.0], [0.5, 1.0]]))
    masks = rasterize_labels([a, b], 10, 10)
    assert masks[1].sum() == 50 and not masks[0].any()
    assert list(merge_fragments([a, b])) == [1]


def test_polygons_from_mask_drops_tiny_fragments():
    m = np.zeros((30, 30), bool)
    m[5:20, 5:20] = True
    m[25, 25] = True
    assert len(polygons_from_mask(m, min_area_px=4.0)) == 1


def _inside_even_odd(px, py, poly):
    """Brute-force even-odd point-in-polygon for reference."""
    inside = np.zeros(px.shape, bool)
    n = len(poly)
    for i in range(n):
        x0, y0 = poly[i]
        x1, y1 = poly[(i + 1) % n]
        if y0 == y1:
            continue
        crosses = ((y0 <= py) & (py < y1)) | ((y1 <= py) & (py < y0))
        xs = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
        inside ^= crosses & (px < xs)
    return inside


def test_rasterize_polygons_matches_pixel_centre_rule():
    from sunkit.io import rasterize_polygons

    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 2 * np.pi, 40))
    r = rng.uniform(8, 20, 40)
    poly = np.c_[25.3 + r * np.cos(t), 21.7 + r * np.sin(t)]
    yy, xx = np.mgrid[:45, :50]
    ref = _inside_even_odd(xx + 0.5, yy + 0.5, poly)
    assert np.array_equal(rasterize_polygons([poly], 45, 50), ref)


def test_mask_outlines_px_round_trip_keeps_each_class_and_drops_nothing_big():
    yy, xx = np.mgrid[:120, :160]
    disc = (xx - 80.0) ** 2 + (yy - 60.0) ** 2 <= 40.0**2
    band = np.zeros_like(disc)
    band[100:108, 50:110] = True
    band[10:14, 10:20] = True  # a second fragment
    outlines = mask_outlines_px(np.stack([disc, band]))
    assert set(outlines) == {"disc_surface", "disc_edge"}
    assert len(outlines["disc_surface"]) == 1 and len(outlines["disc_edge"]) == 2
    assert all(isinstance(v, float) for p in outlines["disc_edge"] for xy in p for v in xy)  # JSON-ready
    back = outline_masks(outlines, 120, 160)
    for got, want in zip(back, (disc, band), strict=True):
        assert (got & want).sum() / (got | want).sum() > 0.9
    assert not outline_masks({"disc_surface": []}, 120, 160).any()

