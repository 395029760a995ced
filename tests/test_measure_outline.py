"""sunkit.measure.outline: region outlines and the share hidden by occluders."""

from __future__ import annotations

import numpy as np
from test_measure_helpers import front_head, occluded_front


def test_outline_occlusion_counts_a_nearer_surface_and_not_a_missing_depth():
    from sunkit.measure.outline import outline_occlusion, region_boundary_px

    for leaf_depth, hidden_range, unknown_range in ((400, (0.15, 0.6), (0.0, 0.05)), (0, (0.0, 0.0), (0.15, 0.6))):
        cap, masks = occluded_front(leaf_depth)
        uv = region_boundary_px(masks[0])
        hidden, unknown = outline_occlusion(cap.depth.astype(float), masks[0], uv, np.full(len(uv), 600.0),
                                            margin_mm=30.0)
        assert hidden_range[0] <= hidden <= hidden_range[1], leaf_depth
        assert unknown_range[0] <= unknown <= unknown_range[1], leaf_depth
    cap, masks = front_head()
    uv = region_boundary_px(masks[0])
    assert outline_occlusion(cap.depth.astype(float), masks[0], uv, np.full(len(uv), 600.0), margin_mm=30.0)[0] == 0.0
