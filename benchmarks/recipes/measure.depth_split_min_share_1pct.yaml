# Candidate D3 (benchmarks/field.md, "A spill onto a head behind, under 3 % of the mask"): the depth
# split removes a departing part of a front mask from 1 % of the mask. Adopted: this is now the
# default (MeasureConfig.depth_split_min_share); measure.depth_split_min_share_3pct.yaml restores
# the earlier 3 %.
depth_split_min_share: 0.01
