# Refiner-only training that grows the refiner a row-context branch (RefinerConfig.strip_context,
# models.seam.refine.StripContext: each crop row's mean and max along the whole crop, added back
# at the two coarsest levels), from stage 9's weights on stage 9's images and recipe. Why: the
# held-out renderer's misses after stage 9 were found only in stretches (20-46 % of the seam's
# pixels above threshold, the rest under 0.25): the U-Net judges each 40-80 px stretch alone.
# The branch starts at zero, so training begins from stage 9's very output. 40 minutes of this
# (7,144 refiner steps, 2 threads), stage 9 -> 10: held-out renderer AP50 / AP75 / AP90 0.869 /
# 0.765 / 0.620 -> 0.868 / 0.777 / 0.647 (its 10 lost seams still lost); tuning 404 AP90 0.760
# -> 0.807; alt 41 0.915 -> 0.932; fresh 200 (seed 9090) AP50 0.990 -> 1.000, AP90 0.785 the same;
# the 15-minute fine-tune gate 1.000 / 0.931 / 0.820, 1.000 / 0.959 / 0.850, 0.980 / 0.980 / 0.831.
architecture: mobilenet_v3_fpn_cpu
seed: 15
batch_size: 4
warmup_steps: 100
init_lr_scale: 0.35
refiner_fraction: 1.0
refiner_lr: 0.0015
refiner_batch: 8
refiner_line_p: 0.35
mine_minutes: 15.0
checkpoint_minutes: 3.0
refiner_scale_range: [0.55, 1.1]
refiner:
  strip_context: true
augment:
  repaint_p: 0.25
  redraw_p: 0.3
  redraw_even_p: 0.6
