# Front views: the depth split counts every depth pixel outside the depth core, barriers too
# (benchmarks/field.md, "The depth split's count of what departs"). Candidate D2.
depth_split_count_barriers: true
