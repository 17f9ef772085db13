# Refiner-only training from stage 12 with the refiner grown a windowed row context
# (refine.LocalStripContext, refiner.local_context) and two sets rich in partly cleaned corners
# added (make train-default: "partly0", "partly1"), otherwise stage 12's recipe
# (configs/train_seam_refiner_fine.yaml). Why: on partly cleaned seams 43 % of the wrong pixels
# lie more than 1.5 px from the truth's edge (knife traces called seam, slivers beside them
# missed; 12 % on whole seams), and the row context tells every stretch of the crop what the
# whole strip holds; 22 minutes of stage 12's recipe with those sets alone left partly cleaned
# seams' AP90 where it was (0.30). 52 minutes of this (14,332 refiner steps, 2 threads), stage
# 12 -> 13, shipped with the threshold chosen again (0.776 -> 0.773): AP90 on 500 fresh images
# (seeds 9090, 5151, 5252) 0.842 / 0.836 / 0.740 -> 0.842 / 0.835 / 0.798 (partly cleaned 0.30 /
# 0.22 / 0.29 -> 0.32 / 0.22 / 0.42); the bench's 77001 0.881 -> 0.901; test 303 0.769 -> 0.792;
# alt 41 0.980 -> 0.960; the held-out renderer zero-shot AP50 0.930 -> 0.959 (AP90 0.719 ->
# 0.742); the 15-minute fine-tune gate 1.000 / 0.959 / 0.879, 1.000 / 0.970 / 0.810 and
# 1.000 / 0.970 / 0.870.
# Not kept: 65 more minutes of this recipe from stage 13 (init_lr_scale 0.25, seed 23, 13,401
# steps) moved partly cleaned seams up and whole seams down: AP90 on 9090 / 5151 / 5252 0.851 /
# 0.822 / 0.788 (partly cleaned 0.32 / 0.22 / 0.42 -> 0.34 / 0.29 / 0.46, whole 0.91 / 0.92 /
# 0.87 -> 0.92 / 0.89 / 0.85), 2 of 33 negatives flagged on 9090; its weights averaged with
# stage 13's the same (0.851 / 0.822 / 0.787). A partly cleaned seam's truth is ~5-10 pieces, and on half of them a 5 px opening of
# the truth alone already drops its IoU below 0.9: the slivers are 2-4 px wide.
architecture: mobilenet_v3_fpn_cpu
seed: 19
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
augment:
  repaint_p: 0.25
  redraw_p: 0.3
  redraw_even_p: 0.6
