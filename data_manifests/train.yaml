name: train
description: >-
  Synthetic training set for the segmentation model: 650 plants (1300 RGB-D captures, front + side), mixed cameras (D435 640x480, D455 848x480, 1280x720), default profile; split column train/val (val drawn per plant with probability 0.1).
generator: {n_plants: 650, seed: 101, camera: mixed, profile: default}
files: 5204
samples_sha256: 4706a521cd08fef8ec8e6fb3de329ba91902c916508337afbdee1600512708d2
