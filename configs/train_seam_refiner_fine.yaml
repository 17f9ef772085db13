# Refiner-only training from stage 11 with the refiner grown a residual block at full
# resolution (refine.FullResBlock, refiner.full_res_block), otherwise stage 11's recipe
# (configs/train_seam_refiner_crop_dice.yaml) and sets. Why: after stage 11 the refiner's loss
# on unseen images equals its loss on its own training images, so it underfits rather than
# overfits, and its masks regress to a typical width (strips under 10 px 0.35 px too wide,
# those from 14 px 0.13 px too narrow on the fresh set), with two convolutions at full
# resolution deciding where the edges lie. 50 minutes of this (15,092 refiner steps, 2 threads),
# stage 11 -> 12, shipped with the last pass at four scales (inference refine_scales) and the
# threshold chosen again (0.755 -> 0.776): fresh 200 (seed 9090) AP90 0.786 -> 0.842; the bench's
# 77001 0.827 -> 0.881; 300 fresh images (seeds 5151, 5252) 0.789 / 0.732 -> 0.836 / 0.740;
# alt 41 / 31 0.957 / 0.951 -> 0.980 / 0.979; tuning 404 0.784 -> 0.757, test 303 0.774 -> 0.769;
# the held-out renderer zero-shot AP50 0.940 -> 0.930 (AP90 0.776 -> 0.719); the 15-minute
# fine-tune gate 0.980 / 0.980 / 0.879 and 1.000 / 0.959 / 0.857.
architecture: mobilenet_v3_fpn_cpu
seed: 17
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
augment:
  repaint_p: 0.25
  redraw_p: 0.3
  redraw_even_p: 0.6
