# Front views: the disc surface fit takes its frame from the points within 3 robust scales of
# the median depth (benchmarks/field.md, "A front mask that spilled onto a leaf"). Candidate F.
surface_frame_trim_k: 3.0
