# Weight averaging along one run (benchmarks/segmentation.md, "averaging along a run"): the shipped
# edge model (the parameter average) continued 1,000 optimiser steps (40 x 25 batches of 8) on the
# learning curve's 5,000 crops at a constant learning rate (lrf 1.0), its EMA weights exported every
# 5 epochs (save_period), lr 3.5e-4 throughout (half the compute run's start): the mean of the eight
# snapshots is the candidate.
data: data/edge_crops/lc_5000/samples.csv
variant: mbla-yolo
model_scale: n
classes: [1]            # the disc edge only
init_weights: sunkit/weights/mbla-yolo-edge.pt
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
lr0: 0.00035
lrf: 1.0
momentum: 0.9
warmup_bias_lr: 0.0
skip_empty_masks: true
seed: 14
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/edge_swa
progress: false
save_period: 5
