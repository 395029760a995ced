# Candidate H over a model's settings for its predicted polygons (see measure.model_polygons.yaml)
disc_axis_sparse: false
stray_drop_no_depth: true
min_band_points_axis: 200
u_edge_disc_px: 1.0
u_edge_band_px: 4.0
exclude_hidden_band_outline: true
