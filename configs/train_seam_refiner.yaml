# Refiner-only continued training (stage 3 of models/weights/seam.pt, see its manifest): the
# detector is kept as it is and the whole time budget goes to the full-resolution refiner,
# which decides what is seam and what is not. Run it on the usual set plus a hard set with many
# cleaned corners and imperfect passes (`seampath synth wrist --negatives 0.35
# --partly-cleaned 0.45`): the knife trace left by a cut is the false seam the model confused
# most (test negatives flagged, half-cleaned seams segmented whole). Crops along the detector's
# detections are mined once, at the start.
architecture: mobilenet_v3_fpn_cpu
seed: 3
batch_size: 4
warmup_steps: 100
init_lr_scale: 0.5
refiner_fraction: 1.0
refiner_lr: 0.003
refiner_batch: 8
refiner_line_p: 0.35
mine_minutes: 15.0
checkpoint_minutes: 3.0
# the refiner's crop scales this stage was trained at (before stage 6 zoomed in)
refiner_scale_range: [0.75, 1.35]
