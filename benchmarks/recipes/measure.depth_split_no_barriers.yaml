# The depth split as before the count of barrier pixels (benchmarks/field.md, "The depth split's
# count of what departs"): only non-barrier depth pixels outside the core count.
depth_split_count_barriers: false
