# Candidate E for a model's masks (benchmarks/measurement.md, "A band seen edge-on"), applied to a
# model's predicted polygons measured through `sunkit measure --masks labels`: the model defaults
# of measure.model_polygons.yaml but for min_band_points_axis.
disc_axis_sparse: false
stray_drop_no_depth: true
min_band_points_axis: 100
u_edge_disc_px: 1.0
u_edge_band_px: 4.0
