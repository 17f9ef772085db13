# Stage 16: stage 13's recipe (configs/train_seam_refiner_local.yaml) continued from stage 13's
# weights on the same images at stage 14's lower learning rate (init_lr_scale 0.25), each crop's
# loss weighed by how wrong it is against the batch (refiner_hard_weight 1: weight = crop loss /
# batch mean, at most 4). Why: on the bench's 200 images (seed 77001) the stage-13 seams under
# IoU 0.9 are nearly all just under it (0.77-0.90), their wrong pixels 87 % within a pixel of
# the truth's edge, and each such seam's error one-sided (a width read a pixel too wide or
# narrow all along it: FP 315 / FN 2 px, FP 58 / FN 306), on the low-contrast looks (whole
# seams reaching 0.9: cream 0.77, light oak 0.64, white 0.81; grey, walnut, mahogany 1.00).
# Stage 14 (the same continuation without the weighting) moved AP90 by +-0.02.
# Measured, not shipped (70 min from stage 13, seed 31, 23,416 refiner steps on stage 13's sets,
# threshold chosen again on tune 404 + alt 41: 0.800), AP50 / AP90 stage 13 -> 16
# (evaluate_segmenter, 2 threads): fresh 9090 1.000 / 0.842 -> 1.000 / 0.840 (negatives
# flagged 0 -> 1 of 33); 5151 1.000 / 0.835 -> 1.000 / 0.840; 5252 1.000 / 0.798 -> 1.000 /
# 0.773; the bench's 200 (77001) 0.990 / 0.806 -> 0.999 / 0.804 (whole seams 0.859 -> 0.847,
# partly cleaned 0.210 -> 0.265; flagged 0 -> 1 of 32); test 303 0.792 -> 0.796; alt 41
# 0.960 -> 1.000; the held-out renderer zero-shot 0.959 / 0.742 -> 1.000 / 0.761 (AP75 0.898 ->
# 0.929). The weighting helped the unfamiliar looks, not AP90 on our own: the +-0.02 again.
architecture: mobilenet_v3_fpn_cpu
seed: 31
batch_size: 4
warmup_steps: 100
init_lr_scale: 0.25
refiner_fraction: 1.0
refiner_lr: 0.0015
refiner_batch: 8
refiner_line_p: 0.35
refiner_dice: crop
refiner_dice_weight: 1.0
refiner_edge_weight: 1.0
refiner_hard_weight: 1.0
mine_minutes: 15.0
checkpoint_minutes: 3.0
refiner_scale_range: [0.55, 1.1]
refiner:
  strip_context: true
  full_res_block: true
  local_context: true
augment:
  repaint_p: 0.25
  redraw_p: 0.3
  redraw_even_p: 0.6
