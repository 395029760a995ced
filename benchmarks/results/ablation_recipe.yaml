# The committed ablation run (benchmarks/results/ablation.csv): 2-core CPU, about 4 min of
# training per variant from a random initialisation (12 epochs of 160 images at 320 px, one two-class
# model per variant), scored on every labelled capture of the benchmark card (reference procedure).
# Far too short for the paper's numbers: the edge columns are 0 for every variant. Command:
#   sunkit ablation data/train/samples.csv --out runs/ablation --combined --epochs 12 --imgsz 320 \
#     --batch 8 --workers 1 --max-batches 20 --eval-csv data/benchmark/samples.csv --eval-split all --quiet \
#     --set nbs=8 --set warmup_epochs=1.0 --set warmup_min_iters=30 --set close_mosaic=2 --set threads=2
recipe:
  epochs: 12
  imgsz: 320
  batch: 8
  seed: 0
  device: cpu
  workers: 1
  val: false
  max_batches: 20
  time_budget_min: null
  overrides:
    nbs: 8
    warmup_epochs: 1.0
    warmup_min_iters: 30
    close_mosaic: 2
    threads: 2
single_task: false
eval_csv: data/benchmark/samples.csv
eval_split: null
