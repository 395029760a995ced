name: benchmark
description: >-
  Synthetic benchmark of 100 plants (the paper's study size), 200 RGB-D captures (front + side, mixed cameras), all split 'test', with exact truth (truth.csv) and three simulated calliper repeats per trait (measurements.csv).
generator: {n_plants: 100, seed: 202, camera: mixed, profile: default, split: test}
files: 804
samples_sha256: 2fc7bb0099c0af3b7f352b2a2edd3c4fce0793d922ed7adc81dbd98dce45db63
