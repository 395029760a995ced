# The edge model's prototypes read the stride-4 features too (benchmarks/segmentation.md, "the
# prototype basis"): the learning curve's 5k-crop point (benchmarks/recipes/
# edge.learning_curve.train.yaml on data/edge_crops/lc_5000: 40 x 25 batches of 8 = 1,000
# optimiser steps, seed 11, one thread), with one change: model.proto_skip (sunkit.seg.blocks.Proto,
# fine), started at zero so that step 0 is the init model. Equal data, steps and seed: the plain run
# is benchmarks/results/edge_learning_curve/edge_5000.pt.
data: data/edge_crops/lc_5000/samples.csv
variant: mbla-yolo
model_scale: n
classes: [1]            # the disc edge only
init_weights: sunkit/weights/mbla-yolo.pt
init_classes: [1]
imgsz: 320
batch: 8
nbs: 8
epochs: 40
max_batches: 25         # an "epoch" is a fresh random 200-crop subset
close_mosaic: 0
mosaic: 0.0             # the crops are zoom crops already
zoom: 0.0
scale: 0.25
translate: 0.05
warmup_epochs: 0.0
warmup_min_iters: 30
optimizer: AdamW
lr0: 0.0007
lrf: 0.05
momentum: 0.9
warmup_bias_lr: 0.0
skip_empty_masks: true
proto_skip: true
seed: 11
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/edge_proto_skip
progress: false
