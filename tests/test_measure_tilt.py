"""sunkit.measure.tilt: the disc tilt angles."""

from __future__ import annotations

import numpy as np
import pytest

from sunkit.measure import disc_tilt


def test_disc_tilt_angles():
    assert disc_tilt(np.array([0, 0, -1.0])) == pytest.approx((0.0, 0.0))
    cam, hor = disc_tilt(np.array([0, -1.0, -1.0]))  # facing the camera and upwards at 45 deg
    assert cam == pytest.approx(45.0) and hor == pytest.approx(45.0)
