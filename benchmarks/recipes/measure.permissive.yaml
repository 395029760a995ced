# A diagnosis, not a setting to measure with: every thickness withholding and the band-axis
# consistency test turned off, to see what the withheld side views would read
# (benchmarks/measurement.md, "A band seen edge-on"; benchmarks/field.md, "What label masks cannot measure")
min_band_points_axis: 0
min_curve_points: 0
band_radius_consistency: [0.0, 1000.0]
