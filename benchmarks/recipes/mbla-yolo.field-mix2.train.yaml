# Field scenes in the main model's training, with today's chain (benchmarks/field.md, "Field scenes in
# the averaged edge model's training"): the shipped two-class model continued for 600 optimiser steps
# (24 x 25 batches of 8) on the field_train card mixed with the train card, as
# mbla-yolo.field-mix.train.yaml with another seed:
#   sunkit dataset build field_train --out data/field_train
#   sunkit dataset build train --out data/train
#   python benchmarks/crop_mix.py data/field_mix_train data/field_train:600 data/train:1300
data: data/field_mix_train/samples.csv
variant: mbla-yolo
model_scale: n
classes: null          # both classes: 0 disc_surface, 1 disc_edge
init_weights: sunkit/weights/mbla-yolo.pt
imgsz: 320
batch: 8
nbs: 8
epochs: 24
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
seed: 32
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/train_field_mix2
progress: false
