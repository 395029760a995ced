# Stage 5 (the shipped weights of session 5; since session 6 the start of stage 6b,
# sunkit/weights/mbla-yolo.stage6b.train.yaml; TrainConfig fields, sunkit.seg.train): a third zoom
# fine-tune, from the stage-3 export. The stage-3 run was still
# improving at its last epoch, so this one runs longer (165 epochs instead of 110) at the same peak
# learning rate, with more crops (80 % of the images instead of 70 %) and another seed. (A stage 4,
# 63 epochs at lr0 5e-4 from the same start, was measured and not adopted: benchmarks/seg_tuning.md.)
# One torch thread; the other core was left to evaluation while it ran. `make weights` runs
# stage 1, stage 2, stage 3, then this, exports the last epoch, then runs stage 6b:
#   python -m sunkit.seg.train --config sunkit/weights/mbla-yolo.stage5.train.yaml
#   python -c "from sunkit.seg.train import export_weights; export_weights('runs/train_zoom4/last.pt', 'runs/train_zoom4/mbla-yolo-stage5.pt')"
data: data/train/samples.csv
variant: mbla-yolo
model_scale: n
classes: null          # both classes: 0 disc_surface, 1 disc_edge
init_weights: runs/train_zoom2/mbla-yolo-stage3.pt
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
