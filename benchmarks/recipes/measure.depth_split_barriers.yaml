# Front views: the depth split counts every depth pixel outside the depth core, barriers too
# (benchmarks/field.md, "The depth split's count of what departs"). Candidate D2, the default since
# its second judgement; kept as the recipe its judging runs were made with.
depth_split_count_barriers: true
