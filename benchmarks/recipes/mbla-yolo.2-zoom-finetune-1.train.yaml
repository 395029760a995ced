# Step 2 of `make weights`, zoom fine-tune 1 (TrainConfig fields, sunkit.seg.train_config): fine-tune the
# step-1 weights for the two-pass ("zoom") predictor. 60 % of the training images are square crops
# around the head (side 1.05-1.9 x the head box, centre shifted up to 10 %), the rest whole images
# as in step 1, so that one model serves both passes: find the head in the whole image, then segment
# the crop, where a 10 mm rim is several prototype cells high instead of under one.
# `make weights` exports the last epoch (last.pt, not best.pt: the trainer's per-epoch validation
# scores whole images, i.e. the first pass only) to runs/train_zoom/mbla-yolo-zoom-finetune-1.pt.
# The run behind the shipped weights was started with time_budget_min: 80, which resolved to 159
# epochs (first epoch 30 s, 2 torch threads); the count is fixed here. It started from the same
# bytes as step 1's export.
data: data/train/samples.csv
variant: mbla-yolo
model_scale: n
classes: null          # both classes: 0 disc_surface, 1 disc_edge
init_weights: runs/train_mbla/mbla-yolo-whole-images.pt
imgsz: 320
batch: 8
nbs: 8
epochs: 159
time_budget_min: null
max_batches: 25        # an "epoch" is a fresh random 200-image subset of the training split
close_mosaic: 5
warmup_epochs: 1.0
warmup_min_iters: 30
optimizer: AdamW
lr0: 0.001
lrf: 0.05
momentum: 0.9
warmup_bias_lr: 0.0
zoom: 0.6
zoom_min: 1.05
zoom_max: 1.9
zoom_jitter: 0.1
skip_empty_masks: true
seed: 1
device: cpu
threads: 2
workers: 1
cache: true
val: true
val_max_images: 32
val_interval: 1
out: runs/train_zoom
progress: true
