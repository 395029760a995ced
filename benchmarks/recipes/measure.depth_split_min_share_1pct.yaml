# Candidate D3 (benchmarks/field.md, "A spill onto a head behind, under 3 % of the mask"): the depth
# split removes a departing part of a front mask from 1 % of the mask (the default 3 %).
depth_split_min_share: 0.01
