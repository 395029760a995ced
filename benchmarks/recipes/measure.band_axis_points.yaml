# candidate E (benchmarks/measurement.md, "A band seen edge-on"): label masks, the band axis from
# as few band points as the measurement needs at all (min_points)
min_band_points_axis: 100
