# Learning curve of the single-task disc-edge model (benchmarks/edge_learning_curve.py): the same
# number of optimiser steps (40 x 25 batches of 8 = 8,000 crops seen) on training sets of ~1k, ~5k
# and ~20k distinct side-view zoom crops (sunkit.synth.crops, seed 5000, thin rims over-represented).
# The run folder and the data are set per point on the command line (--data, --out).
# Starts from the shipped two-class weights, their disc-edge class row (init_classes [1]).
data: data/edge_crops/lc_1000/samples.csv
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
seed: 11
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/lc_1000
progress: false
