# "Can it fit 200 crops it sees unchanged?" (benchmarks/segmentation.md): the learning curve's recipe
# (edge.learning_curve.train.yaml) with every augmentation off: no zoom, no affine, no colour jitter, no
# flip; three times the steps (3,000), the schedule stretched with them. A diagnostic, nothing ships.
data: runs/mem/crops200.csv
variant: mbla-yolo
model_scale: n
classes: [1]
init_weights: sunkit/weights/mbla-yolo.pt
init_classes: [1]
imgsz: 320
batch: 8
nbs: 8
epochs: 120           # three times the steps: 3,000
max_batches: 25
close_mosaic: 0
mosaic: 0.0
zoom: 0.0
scale: 0.0
translate: 0.0
hsv_h: 0.0
hsv_s: 0.0
hsv_v: 0.0
fliplr: 0.0
warmup_epochs: 0.0
warmup_min_iters: 30
optimizer: AdamW
lr0: 0.0007
lrf: 0.05
momentum: 0.9
warmup_bias_lr: 0.0
skip_empty_masks: true
seed: 11
device: cpu
threads: 1
workers: 0
cache: true
val: false
out: runs/mem/noaug3k
progress: false
