name: demo
description: >-
  A few synthetic plants (front + side RGB-D captures each, mixed cameras) with exact truth and simulated calliper repeats; made in seconds; the default input of `make demo` and the notebooks.
generator: {n_plants: 4, seed: 7, camera: mixed, profile: default}
files: 36
samples_sha256: d20d811c24a02ed201b52a5344a484766d777eb523d8f6b8c52f68b6222d8ea6
