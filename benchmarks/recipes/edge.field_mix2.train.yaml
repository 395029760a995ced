# Field scenes in the averaged edge model's training (benchmarks/field.md, "Field scenes in the
# averaged edge model's training"): the shipped edge model (the parameter average) continued for
# 1,000 optimiser steps (40 x 25 batches of 8) on 2,000 field-profile crops (neighbouring heads,
# leaves over the rim; seed 6000) mixed with the first 2,000 of its own default crops (seed 5000).
# The crops and the mix:
#   sunkit synth-crops data/edge_crops/field_s6000 --crops 2000 --seed 6000 --profile field
#   python benchmarks/crop_mix.py data/edge_crops/field_mix2 data/edge_crops/field_s6000:2000 \
#     data/edge_crops/ship_5000:2000
data: data/edge_crops/field_mix2/samples.csv
variant: mbla-yolo
model_scale: n
classes: [1]            # the disc edge only
init_weights: sunkit/weights/mbla-yolo-edge.pt
imgsz: 320
batch: 8
nbs: 8
epochs: 40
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
seed: 31
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/edge_field_mix2
progress: false
