# The colour-variety fine-tune (TrainConfig fields, sunkit.seg.train_config; not shipped): a zoom fine-tune
# from the shipped weights (step 5 of `make weights`) with stronger photometric augmentation: hue
# jitter +-21.6 degrees (hsv_h 0.06 instead of 0.015), a colour cast of up to exp(+-0.2) on red and
# blue, a blur on 30 % of the images and sensor noise up to sigma 6 grey levels. The question it
# answers: does training for other cameras and light keep the accuracy on our own look and raise it
# on shifted looks (sunkit.synth.appearance)? Judged by the rule in benchmarks/segmentation.md,
# fixed before it finished. Run:
#   python -c "from sunkit.seg.weights import export_weights; export_weights('runs/train_zoom6/last.pt', 'runs/train_zoom6/mbla-yolo-zoom-finetune-4.pt')"
#   sunkit train --config benchmarks/recipes/mbla-yolo.colour-variety.train.yaml
data: data/train/samples.csv
variant: mbla-yolo
model_scale: n
classes: null          # both classes: 0 disc_surface, 1 disc_edge
init_weights: runs/train_zoom6/mbla-yolo-zoom-finetune-4.pt
imgsz: 320
batch: 8
nbs: 8
epochs: 90
time_budget_min: null
max_batches: 25        # an "epoch" is a fresh random 200-image subset of the training split
close_mosaic: 5
warmup_epochs: 1.0
warmup_min_iters: 30
optimizer: AdamW
lr0: 0.0006
lrf: 0.05
momentum: 0.9
warmup_bias_lr: 0.0
zoom: 0.8
zoom_min: 1.05
zoom_max: 1.9
zoom_jitter: 0.1
skip_empty_masks: true
hsv_h: 0.06
white_balance: 0.2
blur: 0.3
noise: 6.0
seed: 8
device: cpu
threads: 1
workers: 1
cache: true
val: true
val_max_images: 32
val_interval: 1
out: runs/train_colour_variety
progress: false
