# The CPU recipe of the shipped seam model (models/seam/train.py: TrainConfig documents each key).
architecture: mobilenet_v3_fpn_cpu
seed: 0
batch_size: 4
det_lr: 0.02
warmup_steps: 100
refiner_fraction: 0.4
refiner_lr: 0.003
refiner_batch: 8
checkpoint_minutes: 3.0
# the refiner's crop scales this stage was trained at (before stage 6 zoomed in)
refiner_scale_range: [0.75, 1.35]
