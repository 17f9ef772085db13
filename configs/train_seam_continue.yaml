# Continued training of the shipped seam model (stage 2 of models/weights/seam.pt, see its
# manifest): the CPU recipe of configs/train_seam.yaml, started from the stage-1 weights
# (`--init`) with a larger learning-rate share than a profile fine-tune, an even time split, and
# the refiner trained on hard negatives (crops along the images' straight edges and along the
# detector's own detections, re-mined every 15 minutes of detector training).
architecture: mobilenet_v3_fpn_cpu
seed: 1
batch_size: 4
det_lr: 0.02
warmup_steps: 100
init_lr_scale: 0.5
refiner_fraction: 0.5
refiner_lr: 0.003
refiner_batch: 8
refiner_line_p: 0.35
mine_minutes: 15.0
checkpoint_minutes: 3.0
# stage 2 trains the whole detector on from stage 1 (not a fine-tune to a few images)
freeze_backbone: false
# the refiner's crop scales this stage was trained at (before stage 6 zoomed in)
refiner_scale_range: [0.75, 1.35]
