# The committed edge-task ablation (benchmarks/results/ablation_edge.csv): one single-task disc-edge
# model per variant, trained from a random initialisation on the edge model's 5,000 side-view zoom
# crops (600 optimiser steps: 24 x 25 batches of 8, 320 px, one thread; two variants per core) and
# scored (mask P, R, mAP50) on 200 held-out crops of other plants
# (`sunkit synth-crops data/edge_crops/abl_eval_s7777 --crops 200 --seed 7777`). Far too short to rank
# the variants (edge mAP50 0.08-0.14 against the shipped edge model's 0.842 on the same crops).
# The crops: `make edge-crops` then the first 5,000 (`data/edge_crops/lc_5000`, `make edge-curve`).
# Two commands, one per core, each with two of the four --variant:
#   sunkit ablation data/edge_crops/lc_5000/samples.csv --out runs/abl_edge_a --task disc_edge \
#     --variant yolo11n-seg --variant yolo11n-seg-ckmb --epochs 24 --imgsz 320 --batch 8 \
#     --max-batches 25 --seed 0 --workers 0 --no-val \
#     --eval-csv data/edge_crops/abl_eval_s7777/samples.csv --eval-split all -q \
#     --set nbs=8 --set warmup_epochs=1.0 --set warmup_min_iters=30 --set close_mosaic=0 \
#     --set mosaic=0.0 --set zoom=0.0 --set scale=0.25 --set translate=0.05 --set optimizer=AdamW \
#     --set lr0=0.0007 --set lrf=0.05 --set momentum=0.9 --set warmup_bias_lr=0.0 \
#     --set skip_empty_masks=true --set threads=1 --set cache=true
#   (the same with --out runs/abl_edge_b --variant yolo11n-seg-ladh --variant mbla-yolo)
recipe:
  epochs: 24
  imgsz: 320
  batch: 8
  seed: 0
  device: cpu
  workers: 0
  val: false
  max_batches: 25
  time_budget_min: null
  overrides:
    nbs: 8
    warmup_epochs: 1.0
    warmup_min_iters: 30
    close_mosaic: 0
    mosaic: 0.0
    zoom: 0.0
    scale: 0.25
    translate: 0.05
    optimizer: AdamW
    lr0: 0.0007
    lrf: 0.05
    momentum: 0.9
    warmup_bias_lr: 0.0
    skip_empty_masks: true
    threads: 1
    cache: true
single_task: true
eval_csv: data/edge_crops/abl_eval_s7777/samples.csv
eval_split: null
task: disc_edge
