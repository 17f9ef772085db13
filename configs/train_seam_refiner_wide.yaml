# Refiner-only training from stage 13 with the refiner grown a second full-resolution block,
# its first convolution dilated 2 (refine.FullResBlock, refiner.wide_full_res_block), on stage
# 13's sets, otherwise stage 13's recipe (configs/train_seam_refiner_local.yaml). Why: the
# stage-13 refiner underfits (AP90 0.770 on 100 of its own training images, 0.80-0.84 on fresh
# ones) and 65 more minutes of its recipe (stage 14) traded whole seams for partly cleaned
# ones; what is still lost is decided at full resolution (narrow strips a third of a pixel too
# wide or too narrow, 2-4 px slivers beside a knife trace).
# Measured, NOT shipped (stage 15, 2026-12-22): seampath train --init models/weights/seam.pt
# --data <train2> <hard> <alt0> <partly0> <partly1> --val <val 202> --config this --minutes 55
# --threads 2 (14,095 refiner steps; mean loss per 2,000 steps 0.213 ... 0.195, as
# stage 14's), threshold chosen again (0.812). AP50 / AP75 / AP90, stage 13 -> this:
# fresh 9090 1.000 / 0.979 / 0.842 -> 1.000 / 0.970 / 0.841, fresh 5151 1.000 / 0.990 / 0.835
# -> 1.000 / 0.990 / 0.820, fresh 5252 1.000 / 0.969 / 0.798 -> 1.000 / 0.937 / 0.763, test
# 303 AP90 0.792 -> 0.814, alt 41 AP90 0.960 -> 0.937, held-out renderer zero-shot 0.959 /
# 0.898 / 0.742 -> 1.000 / 0.898 / 0.758 (missed at the threshold 7 -> 6 of 80). More capacity
# where the edges are decided did not move AP90 in this budget.
architecture: mobilenet_v3_fpn_cpu
seed: 29
batch_size: 4
warmup_steps: 100
init_lr_scale: 0.35
refiner_fraction: 1.0
refiner_lr: 0.0015
refiner_batch: 8
refiner_line_p: 0.35
refiner_dice: crop
refiner_dice_weight: 1.0
refiner_edge_weight: 1.0
mine_minutes: 15.0
checkpoint_minutes: 3.0
refiner_scale_range: [0.55, 1.1]
refiner:
  strip_context: true
  full_res_block: true
  local_context: true
  wide_full_res_block: true
augment:
  repaint_p: 0.25
  redraw_p: 0.3
  redraw_even_p: 0.6
