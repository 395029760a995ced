# Step 5 of `make weights`, zoom fine-tune 4 (TrainConfig fields, sunkit.seg.train_config): from the step-4
# export; step 4's recipe with 110 epochs and another seed, on one torch thread (84 min). It was
# chosen over an alternative (150 epochs, lr0 6e-4, seed 6) and two ensembles by a rule fixed before
# either run finished (benchmarks/segmentation.md). `make weights` exports its last epoch to
# sunkit/weights/mbla-yolo.pt, the shipped weights.
data: data/train/samples.csv
variant: mbla-yolo
model_scale: n
classes: null          # both classes: 0 disc_surface, 1 disc_edge
init_weights: runs/train_zoom4/mbla-yolo-zoom-finetune-3.pt
imgsz: 320
batch: 8
nbs: 8
epochs: 110
time_budget_min: null
max_batches: 25        # an "epoch" is a fresh random 200-image subset of the training split
close_mosaic: 5
warmup_epochs: 1.0
warmup_min_iters: 30
optimizer: AdamW
lr0: 0.0007
lrf: 0.05
momentum: 0.9
warmup_bias_lr: 0.0
zoom: 0.8
zoom_min: 1.05
zoom_max: 1.9
zoom_jitter: 0.1
skip_empty_masks: true
seed: 7
device: cpu
threads: 1
workers: 1
cache: true
val: true
val_max_images: 32
val_interval: 1
out: runs/train_zoom6
progress: false
