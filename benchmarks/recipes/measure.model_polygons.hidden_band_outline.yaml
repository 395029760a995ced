# Candidate H over a model's settings for its predicted polygons (see measure.model_polygons.yaml)
# `eval_field.py runs/tuneall --samples SEGMENT/samples.csv --masks labels --config THIS`) with the
# settings of `MeasureConfig.for_masks("model")`, as eval_segmentation.py measures them.
disc_axis_sparse: false
stray_drop_no_depth: true
min_band_points_axis: 200
exclude_hidden_band_outline: true
