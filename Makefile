# sunkit: two commands do all the set-up on a fresh machine: `make demo` and `make test`.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
LOCK_HASH := $(shell sha256sum environment.lock | cut -c1-16)
STAMP := $(VENV)/.stamp-$(LOCK_HASH)
PY := $(VENV)/bin/python
DEB_LIBS := libusb-1.0-0 libgl1 libgomp1
# test workers: 2 cores here
PYTEST_WORKERS ?= 2

.PHONY: all demo test lab lint sysdeps venv clean bench weights weights-edge edge-crops edge-curve docs

all: test

sysdeps:
	@missing=""; for p in $(DEB_LIBS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ]; then \
	    echo "installing Debian libraries for open3d:$$missing"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing) >/dev/null || exit 1; \
	  else \
	    echo "open3d needs Debian libraries:$$missing. Run: sudo apt-get install -y$$missing"; exit 1; \
	  fi; \
	fi

# pip keeps no wheel cache: on a fresh machine the environment alone takes about 3.6 GB of disk
$(STAMP): environment.lock pyproject.toml
	@$(MAKE) -s sysdeps
	@if [ ! -x $(PY) ]; then $(PYTHON) -m venv $(VENV); fi
	@rm -f $(VENV)/.stamp-*
	$(PY) -m pip install -q --no-cache-dir -r environment.lock
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/sunkit demo --out runs/demo

test: $(STAMP)
	$(VENV)/bin/ruff check sunkit tests benchmarks docs
	$(VENV)/bin/python -m pytest -n $(PYTEST_WORKERS) -q tests

lint: $(STAMP)
	$(VENV)/bin/ruff check sunkit tests benchmarks docs

# JupyterLab on notebooks/ with the project's lab settings (notebooks/.jupyter/labconfig/page_config.json:
# dash's unbuilt @plotly/dash-jupyterlab extension off and no "Build Recommended" dialog; see
# notebooks/.jupyter/README.md) and without Open3D's WebRTC visualiser banner in every kernel
lab: $(STAMP)
	JUPYTER_CONFIG_PATH="$(CURDIR)/notebooks/.jupyter$${JUPYTER_CONFIG_PATH:+:$$JUPYTER_CONFIG_PATH}" \
	OPEN3D_DISABLE_WEB_VISUALIZER=true $(VENV)/bin/jupyter lab notebooks/

# the shipped segmentation weights from scratch (about 6 h 30 min on a 2-core CPU): the train card,
# step 1 on whole images (its best epoch exported), then zoom fine-tunes 1-4, each from the previous
# step's export (their last epoch exported: the trainer's validation scores whole images only); the
# recipes are benchmarks/recipes/mbla-yolo.N-*.train.yaml. The model card is then written by
# `benchmarks/eval_segmentation.py --model-card`.
weights: $(STAMP)
	@if [ ! -f data/train/samples.csv ]; then $(VENV)/bin/sunkit dataset build train --out data/train; fi
	$(VENV)/bin/sunkit train --config benchmarks/recipes/mbla-yolo.1-whole-images.train.yaml --export runs/train_mbla/mbla-yolo-whole-images.pt
	$(VENV)/bin/sunkit train --config benchmarks/recipes/mbla-yolo.2-zoom-finetune-1.train.yaml
	$(PY) -c "from sunkit.seg.weights import export_weights; export_weights('runs/train_zoom/last.pt', 'runs/train_zoom/mbla-yolo-zoom-finetune-1.pt')"
	$(VENV)/bin/sunkit train --config benchmarks/recipes/mbla-yolo.3-zoom-finetune-2.train.yaml
	$(PY) -c "from sunkit.seg.weights import export_weights; export_weights('runs/train_zoom2/last.pt', 'runs/train_zoom2/mbla-yolo-zoom-finetune-2.pt')"
	$(VENV)/bin/sunkit train --config benchmarks/recipes/mbla-yolo.4-zoom-finetune-3.train.yaml
	$(PY) -c "from sunkit.seg.weights import export_weights; export_weights('runs/train_zoom4/last.pt', 'runs/train_zoom4/mbla-yolo-zoom-finetune-3.pt')"
	$(VENV)/bin/sunkit train --config benchmarks/recipes/mbla-yolo.5-zoom-finetune-4.train.yaml
	$(PY) -c "from sunkit.seg.weights import export_weights; export_weights('runs/train_zoom6/last.pt', 'sunkit/weights/mbla-yolo.pt')"

# the shipped disc-edge model from scratch: 5,000 side-view crops (about 21 min on one core), then
# 1,000 optimiser steps from the shipped weights' edge row (68 min on one CPU thread), exported; then
# 2,500 more steps from that export (the compute run, 106 min), exported; the shipped file is the
# parameter average of the two exports (benchmarks/segmentation.md, "averaged weights"): about 3 h 15 min
weights-edge: $(STAMP)
	$(VENV)/bin/sunkit synth-crops data/edge_crops/ship_5000 --crops 5000 --seed 5000 --thick-keep 0.6 -q
	$(VENV)/bin/sunkit train --config benchmarks/recipes/edge.learning_curve.train.yaml --data data/edge_crops/ship_5000/samples.csv --out runs/edge --export runs/edge/mbla-yolo-edge-1000-steps.pt
	$(VENV)/bin/sunkit train --config benchmarks/recipes/edge.compute.train.yaml --data data/edge_crops/ship_5000/samples.csv --out runs/edge_compute --export runs/edge_compute/edge.pt
	$(PY) -c "from sunkit.seg.weights import save_average; save_average(['runs/edge/mbla-yolo-edge-1000-steps.pt', 'runs/edge_compute/edge.pt'], 'sunkit/weights/mbla-yolo-edge.pt')"

# the disc-edge model's training stream: 20,000 side-view zoom crops of seed 5000, thin rims
# over-represented (resumable; about 4 crops/s per core, 1.4 h on one core, 4.6 GB; git-ignored)
edge-crops: $(STAMP)
	$(VENV)/bin/sunkit synth-crops data/edge_crops/train_s5000 --crops 20000 --seed 5000 --thick-keep 0.6 -q

# the edge model's learning curve (benchmarks/segmentation.md): 1k, 5k and 20k crops at 1,000 optimiser
# steps each, scored on held-out and training scenes (about 50 min of one core per point; resumable)
edge-curve: edge-crops
	$(PY) benchmarks/edge_learning_curve.py curve

# the HTML reference of the public API (pdoc, numpydoc docstrings) -> docs/_build/index.html;
# any pdoc warning is an error (tests/test_docs.py builds it too, so `make test` fails on one)
docs: $(STAMP)
	$(PY) docs/build.py --out docs/_build --strict

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) runs .pytest_cache docs/_build
