# Step 4 of `make weights`, zoom fine-tune 3 (TrainConfig fields, sunkit.seg.train_config): from the step-3
# export. Step 3 was still improving at its last epoch, so this one runs longer (165 epochs instead
# of 110) at the same peak learning rate, with more crops (80 % of the images instead of 70 %) and
# another seed; one torch thread. (A shorter alternative from the same start, 63 epochs at lr0 5e-4,
# was measured and not adopted: benchmarks/segmentation.md.) `make weights` exports its last epoch
# to runs/train_zoom4/mbla-yolo-zoom-finetune-3.pt.
data: data/train/samples.csv
variant: mbla-yolo
model_scale: n
classes: null          # both classes: 0 disc_surface, 1 disc_edge
init_weights: runs/train_zoom2/mbla-yolo-zoom-finetune-2.pt
imgsz: 320
batch: 8
nbs: 8
epochs: 165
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
seed: 5
device: cpu
threads: 1
workers: 1
cache: true
val: true
val_max_images: 32
val_interval: 1
out: runs/train_zoom4
progress: false
