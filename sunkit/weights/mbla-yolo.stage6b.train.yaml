# Stage 6b (the shipped weights sunkit/weights/mbla-yolo.pt since session 6; TrainConfig fields,
# sunkit.seg.train): a fourth zoom fine-tune, from the stage-5 export. It ran in session 6 side by
# side with a "stage 6" (150 epochs, lr0 6e-4, seed 6; not shipped), one core each. Both were judged
# by a rule fixed before they finished (benchmarks/seg_tuning.md). This one is stage 5's recipe with
# 110 epochs and another seed, on one torch thread (84 min). `make weights` runs stages 1, 2, 3 and 5,
# exports stage 5 to runs/train_zoom4/mbla-yolo-stage5.pt, then runs this and exports its last epoch:
#   python -m sunkit.seg.train --config sunkit/weights/mbla-yolo.stage6b.train.yaml
#   python -c "from sunkit.seg.train import export_weights; export_weights('runs/train_zoom6/last.pt', 'sunkit/weights/mbla-yolo.pt')"
data: data/train/samples.csv
variant: mbla-yolo
model_scale: n
classes: null          # both classes: 0 disc_surface, 1 disc_edge
init_weights: runs/train_zoom4/mbla-yolo-stage5.pt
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
