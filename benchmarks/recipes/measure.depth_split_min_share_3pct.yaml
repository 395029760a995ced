# The depth split as before candidate D3 (benchmarks/field.md, "A spill onto a head behind, under 3 %
# of the mask"): a departing part of a front mask is removed only from 3 % of the mask.
depth_split_min_share: 0.03
