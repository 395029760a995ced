# The edge model's compute run (benchmarks/segmentation.md, "more optimiser steps"): the learning
# curve's rule sent the next budget to optimiser steps over about 5k distinct crops, not to more
# crops. This recipe continues the shipped 5k-crop edge model (1,000 steps) for 2,500 more steps
# (100 x 25 batches of 8) on the same 5,000 crops, with a fresh linear decay from lr0 7e-4 and
# another seed, so that each "epoch" draws a new random 200-crop subset: 3,500 steps in all.
# Step 2 of `make weights-edge`: the shipped edge model is the parameter average of the 1,000-step
# model (step 1's export, which the run started from: then the shipped file) and this run's export.
data: data/edge_crops/lc_5000/samples.csv
variant: mbla-yolo
model_scale: n
classes: [1]            # the disc edge only
init_weights: runs/edge/mbla-yolo-edge-1000-steps.pt
imgsz: 320
batch: 8
nbs: 8
epochs: 100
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
seed: 12
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/edge_compute
progress: false
