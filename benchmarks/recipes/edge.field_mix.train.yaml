# Field scenes in the edge model's training (benchmarks/field.md): the shipped edge model continued
# for 600 optimiser steps (24 x 25 batches of 8) on 1,000 field-profile crops (neighbouring heads,
# leaves over the rim; seed 6000) mixed with the first 1,000 of its own default crops (seed 5000).
# The mix: `python benchmarks/crop_mix.py data/edge_crops/field_mix data/edge_crops/field_s6000:1000
#   data/edge_crops/lc_5000:1000` (benchmarks/field.md).
data: data/edge_crops/field_mix/samples.csv
variant: mbla-yolo
model_scale: n
classes: [1]            # the disc edge only
init_weights: sunkit/weights/mbla-yolo-edge.pt
imgsz: 320
batch: 8
nbs: 8
epochs: 24
max_batches: 25         # an "epoch" is a fresh random 200-crop subset
close_mosaic: 0
mosaic: 0.0
zoom: 0.0
scale: 0.25
translate: 0.05
warmup_epochs: 0.0
warmup_min_iters: 30
optimizer: AdamW
lr0: 0.00035
lrf: 0.05
momentum: 0.9
warmup_bias_lr: 0.0
skip_empty_masks: true
seed: 21
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/edge_field_mix
progress: false
