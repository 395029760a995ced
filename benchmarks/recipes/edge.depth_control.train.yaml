# The control of edge.depth.train.yaml (benchmarks/segmentation.md, "a depth channel"): the
# shipped edge model continued 1,000 optimiser steps on the same 5,000 crops, seed and schedule,
# RGB only. Equal data, steps and seed: the depth channel is the one difference.
data: data/edge_crops/lc_5000/samples.csv
variant: mbla-yolo
model_scale: n
classes: [1]            # the disc edge only
init_weights: sunkit/weights/mbla-yolo-edge.pt
depth_channel: false
imgsz: 320
batch: 8
nbs: 8
epochs: 40
max_batches: 25
close_mosaic: 0
mosaic: 0.0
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
seed: 13
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/edge_depth_control
progress: false
