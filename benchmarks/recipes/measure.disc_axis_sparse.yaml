# MeasureConfig candidate (benchmarks/measurement.md, "A side view's disc seen at grazing incidence")
disc_axis_sparse: true
