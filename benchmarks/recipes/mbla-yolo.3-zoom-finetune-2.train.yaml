# Step 3 of `make weights`, zoom fine-tune 2 (TrainConfig fields, sunkit.seg.train_config): a second zoom
# fine-tune, from the step-2 export, at a lower peak learning rate (7e-4 instead of 1e-3) with more
# crops (70 % of the images instead of 60 %), another seed, and one torch thread (the other core was
# left to evaluation while it ran). `make weights` exports its last epoch to
# runs/train_zoom2/mbla-yolo-zoom-finetune-2.pt.
# The run behind the shipped weights was started with time_budget_min: 80, which resolved to 110
# epochs (first epoch 44 s); the count is fixed here. It started from the step-2 export
# (sha256 abc38ab7fd95c7cacbd830a53db8763b498fa76f7830ae291ac9b7af795a480c).
data: data/train/samples.csv
variant: mbla-yolo
model_scale: n
classes: null          # both classes: 0 disc_surface, 1 disc_edge
init_weights: runs/train_zoom/mbla-yolo-zoom-finetune-1.pt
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
zoom: 0.7
zoom_min: 1.05
zoom_max: 1.9
zoom_jitter: 0.1
skip_empty_masks: true
seed: 2
device: cpu
threads: 1
workers: 1
cache: true
val: true
val_max_images: 32
val_interval: 1
out: runs/train_zoom2
progress: true
