# A fresh refiner trained beside the shipped detector on a GPU (scripts/gpu_refiner_probe.py):
# does a wider refiner reach the AP at IoU 0.9 that the base-16 one stopped short of on the
# 2-core CPU (stages 13-16: 0.77-0.84 on fresh sets, +-0.02 a stage)? The probe trains this
# recipe twice, the same minutes, at refiner.base_channels 16 and 32, and evaluates both on the
# bench's 200 images. Otherwise stage 13's refiner (configs/train_seam_refiner_local.yaml),
# with a GPU's batch and learning rate, and its crops drawn by worker processes (one draws 64
# crops in ~240 ms, a GPU step takes far less).
architecture: mobilenet_v3_fpn_cpu
seed: 41
batch_size: 4
warmup_steps: 300
init_lr_scale: 1.0
refiner_from_init: false
refiner_workers: 12
refiner_fraction: 1.0
refiner_lr: 0.003
refiner_batch: 64
refiner_line_p: 0.35
refiner_dice: crop
refiner_dice_weight: 1.0
refiner_edge_weight: 1.0
mine_minutes: 15.0
checkpoint_minutes: 3.0
refiner_scale_range: [0.55, 1.1]
refiner:
  base_channels: 16
  strip_context: true
  full_res_block: true
  local_context: true
augment:
  repaint_p: 0.25
  redraw_p: 0.3
  redraw_even_p: 0.6
