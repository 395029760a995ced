# The edge model's compute axis, third point (benchmarks/segmentation.md, "The single-task disc-edge
# model: a third point of the compute axis"): the compute run's export (3,500 steps on the learning
# curve's 5,000 crops) continued for 2,500 more steps (100 x 25 batches of 8) with the compute run's
# schedule (a fresh linear decay from lr0 7e-4) and another seed: 6,000 steps in all, six times the
# learning curve's compute. EMA weights exported every 25 epochs, so that a run cut short still
# leaves a point to score.
data: data/edge_crops/lc_5000/samples.csv
variant: mbla-yolo
model_scale: n
classes: [1]            # the disc edge only
init_weights: runs/edge_compute/edge.pt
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
seed: 15
device: cpu
threads: 1
workers: 0
cache: true
val: false
save_period: 25
out: runs/edge_compute6k
progress: false
