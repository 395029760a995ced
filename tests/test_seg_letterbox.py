"""sunkit.seg.letterbox: the letterbox geometry and its inverse, and the square crop of the zoom pass."""

import numpy as np

from sunkit.seg.letterbox import (
    boxes_to_letterbox,
    crop_square,
    letterbox,
    letterbox_params,
    points_from_letterbox,
    points_to_letterbox,
    scale_boxes,
)

H0, W0 = 480, 640


def test_letterbox_pads_and_scales_exactly():
    # 2x2 blocks of constant colour shrink by exactly 1/2 under bilinear resizing
    rng = np.random.default_rng(0)
    blocks = rng.integers(0, 255, (40, 64, 3), dtype=np.uint8)
    img = np.repeat(np.repeat(blocks, 2, 0), 2, 1)  # (80, 128, 3)
    out, ratio, pad = letterbox(img, (64, 64))
    assert out.shape == (64, 64, 3) and ratio == (0.5, 0.5) and pad == (0.0, 12.0)
    np.testing.assert_array_equal(out[12:52], blocks)
    assert (out[:12] == 114).all() and (out[52:] == 114).all()


def test_letterbox_auto_pads_to_stride_multiple():
    out, ratio, pad = letterbox(np.zeros((50, 70, 3), np.uint8), (320, 320), auto=True)
    assert out.shape[0] % 32 == 0 and out.shape[1] == 320
    (uh, uw), _, (top, bottom, left, right) = letterbox_params((50, 70), (320, 320), auto=True)
    assert (uh + top + bottom, uw + left + right) == out.shape[:2] and pad == (float(left), float(top))


def test_letterbox_no_scaleup_keeps_small_image():
    out, ratio, pad = letterbox(np.full((20, 30, 3), 7, np.uint8), (64, 64), scaleup=False)
    assert ratio == (1.0, 1.0) and pad == (17.0, 22.0)
    assert (out[22:42, 17:47] == 7).all()


def test_letterbox_inverse_mapping_round_trip():
    _, ratio, pad = letterbox(np.zeros((50, 70, 3), np.uint8), (64, 64))
    pts = np.array([[0.0, 0.0], [70.0, 50.0], [12.3, 45.6]])
    np.testing.assert_allclose(points_from_letterbox(points_to_letterbox(pts, ratio, pad), ratio, pad), pts, atol=1e-12)
    boxes = np.array([[1.5, 2.5, 60.0, 49.0]])
    back = scale_boxes(boxes_to_letterbox(boxes, ratio, pad), ratio, pad, (50, 70))
    np.testing.assert_allclose(back, boxes, atol=1e-12)
    # the image's corners land on the content corners of the canvas
    np.testing.assert_allclose(points_to_letterbox(pts[:2], ratio, pad), [[0.0, pad[1]], [64.0, 64.0 - pad[1]]], atol=1e-9)


def test_crop_square_maps_pixels_and_fills_outside():
    img = np.arange(H0 * W0 * 3, dtype=np.uint32).reshape(H0, W0, 3).astype(np.uint8)
    crop, (x0, y0) = crop_square(img, (100.3, 200.0), 50.4)
    assert crop.shape == (50, 50, 3) and (x0, y0) == (75, 175)
    np.testing.assert_array_equal(crop, img[175:225, 75:125])
    # a square leaving the image at the top-left: the outside is grey, the inside still maps exactly
    crop, (x0, y0) = crop_square(img, (5.0, 10.0), 40)
    assert (x0, y0) == (-15, -10)
    assert (crop[:10] == 114).all() and (crop[:, :15] == 114).all()
    np.testing.assert_array_equal(crop[10:, 15:], img[0:30, 0:25])
