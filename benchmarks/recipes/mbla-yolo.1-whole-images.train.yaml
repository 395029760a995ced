# Step 1 of `make weights` (TrainConfig fields, sunkit.seg.train_config): mbla-yolo, both classes, from a
# random initialisation, on whole letterboxed images (mosaic, affine, HSV, flips). `make weights`
# runs it from the repository root and exports the best epoch to runs/train_mbla/mbla-yolo-whole-images.pt,
# which step 2 (mbla-yolo.2-zoom-finetune-1.train.yaml) fine-tunes.
# The run behind the shipped weights was started with time_budget_min: 65, which (first epoch 31 s)
# resolved to the cap of 60 epochs; the fixed count is written here so that the recipe does not
# depend on machine speed. Its export (sha256 830e05c455da6065614704de8bd97464d0c6ab86a9eb3811b0f785c58e4af833)
# is the file step 2 started from (recorded in the shipped weights as
# train_config._resolved.init_weights_sha256 of that step).
data: data/train/samples.csv
variant: mbla-yolo
model_scale: n
classes: null          # both classes: 0 disc_surface, 1 disc_edge
imgsz: 320
batch: 8
nbs: 8                 # no gradient accumulation: more optimizer steps for a short CPU schedule
epochs: 60
time_budget_min: null
max_batches: 20        # an "epoch" is a fresh random 160-image subset of the training split
close_mosaic: 3
warmup_epochs: 1.0
warmup_min_iters: 30
optimizer: auto        # -> AdamW lr 0.001667 (reference rule for small sets)
lrf: 0.01
cos_lr: false
seed: 0
device: cpu
threads: 1             # 1, not 2: on this oversubscribed 2-core machine two OpenMP threads ran 3x slower
workers: 2
cache: true
val: true
val_max_images: 32
val_interval: 1
out: runs/train_mbla
progress: true
