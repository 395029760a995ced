# Field scenes in the main model's training, longer (benchmarks/field.md, "longer"): the field-mix
# main model (mbla-yolo.field-mix.train.yaml, 600 steps) continued for 1,400 more optimiser steps
# (56 x 25 batches of 8) on the same mix of the field_train and train cards, a fresh linear decay
# from lr0 3.5e-4, another seed: 2,000 steps on field scenes in all.
data: data/field_mix_train/samples.csv
variant: mbla-yolo
model_scale: n
classes: null          # both classes: 0 disc_surface, 1 disc_edge
init_weights: runs/train_field_mix/main.pt
imgsz: 320
batch: 8
nbs: 8
epochs: 56
time_budget_min: null
max_batches: 25        # an "epoch" is a fresh random 200-image subset of the training split
close_mosaic: 5
warmup_epochs: 0.0
warmup_min_iters: 30
optimizer: AdamW
lr0: 0.00035
lrf: 0.05
momentum: 0.9
warmup_bias_lr: 0.0
zoom: 0.8
zoom_min: 1.05
zoom_max: 1.9
zoom_jitter: 0.1
skip_empty_masks: true
seed: 23
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/train_field_mix_long
progress: false
