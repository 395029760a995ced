# The batch-32 edge model continued on the field mix (benchmarks/segmentation.md, "The batch-32 edge
# model continued on field crops"): b32 (edge.batch32.train.yaml, exported to runs/edge_b32/edge.pt)
# for 400 more optimiser steps (16 x 25 batches of 32) on the crops of edge.field_mix2.train.yaml:
# 2,000 field-profile crops (seed 6000) and the first 2,000 default crops (seed 5000), at half
# b32's initial learning rate, as the field-mix continuation took half of its base's.
data: data/edge_crops/field_mix2/samples.csv
variant: mbla-yolo
model_scale: n
classes: [1]            # the disc edge only
init_weights: runs/edge_b32/edge.pt
imgsz: 320
batch: 32
nbs: 32
epochs: 16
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
seed: 33
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/edge_b32_field
progress: false
