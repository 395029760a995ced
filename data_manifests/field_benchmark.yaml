name: field_benchmark
description: >-
  Synthetic field benchmark of 40 plants, 80 RGB-D captures (front + side, mixed cameras), all split 'test', field profile: neighbouring plants with visible heads behind, beside and in front of the target (1-4 per scene, some overlapping it), and a leaf in front of the target's disc in about a third of the scenes, hiding at most a third of its outline; labels and truth are the target head's only. samples.csv adds the columns neighbours_visible, neighbours_nearer, occluder and outline_hidden_frac.
generator: {n_plants: 40, seed: 909, camera: mixed, profile: field, split: test}
files: 324
samples_sha256: b2632f398a7c2a89404f92edcb66edee6afd666c8a5babadb86de68b427989a8
