# candidate H (benchmarks/measurement.md, "The band under a leaf"): the band outline that a
# nearer surface borders left out of the boundary planes
exclude_hidden_band_outline: true
