# candidate C (benchmarks/field.md, "A front mask that ran into the head's own petals"): the
# consensus ellipse start for front views whose mask the depth split cut
ellipse_consensus_px: 1.5
