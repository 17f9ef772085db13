# GPU recipe: torchvision's reference architecture, bigger batches (AMP is on automatically).
architecture: resnet50_fpn_v2
seed: 0
batch_size: 8
det_lr: 0.02
warmup_steps: 300
refiner_fraction: 0.3
refiner_batch: 32
detector:
  min_size: 480
  max_size: 640
inference:
  detector_max_side: 640
