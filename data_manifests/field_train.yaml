name: field_train
description: >-
  Synthetic field training set: 300 plants (600 RGB-D captures, front + side), mixed cameras (D435 640x480, D455 848x480, 1280x720), field profile (neighbouring plants with visible heads and leaves in front of the target's disc; only the target head is labelled); split column train/val (val drawn per plant with probability 0.1). samples.csv adds the columns neighbours_visible, neighbours_nearer, occluder and outline_hidden_frac.
generator: {n_plants: 300, seed: 4040, camera: mixed, profile: field}
