# A model's predicted polygons measured through `sunkit measure --masks labels` (e.g.
# `eval_field.py runs/tuneall --samples SEGMENT/samples.csv --masks labels --config THIS`) with the
# settings of `MeasureConfig.for_masks("model")`, as eval_segmentation.py measures them.
disc_axis_sparse: false
stray_drop_no_depth: true
min_band_points_axis: 200
u_edge_disc_px: 1.0
u_edge_band_px: 4.0
