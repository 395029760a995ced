# The single-task disc-edge model at four times the batch (benchmarks/segmentation.md, "a four
# times larger batch"): the learning curve's 5k-crop point (1,000 optimiser steps from the shipped
# two-class weights' edge row, the same 5,000 crops of seed 5000) with batches of 32 instead of 8,
# so each step averages four times the crops (32,000 seen, about six times each), lr0 doubled
# (square-root scaling for AdamW), another seed. Only the batch, its nominal size, lr0 and the
# seed differ from edge.learning_curve.train.yaml.
data: data/edge_crops/ship_5000/samples.csv
variant: mbla-yolo
model_scale: n
classes: [1]            # the disc edge only
init_weights: sunkit/weights/mbla-yolo.pt
init_classes: [1]
imgsz: 320
batch: 32
nbs: 32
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
lr0: 0.0014
lrf: 0.05
momentum: 0.9
warmup_bias_lr: 0.0
skip_empty_masks: true
seed: 16
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/edge_b32
progress: false
