# Fine-tuning a shipped model on a few dozen images of a new profile (use with --init):
# smaller learning rates (init_lr_scale), a short warm-up, the same split of the budget.
architecture: mobilenet_v3_fpn_cpu
seed: 0
batch_size: 4
det_lr: 0.02
init_lr_scale: 0.3
warmup_steps: 50
refiner_fraction: 0.45
refiner_lr: 0.003
checkpoint_minutes: 3.0
