# Refiner-only training that grows the refiner a row-context branch (RefinerConfig.strip_context,
# models.seam.refine.StripContext: each crop row's mean and max along the whole crop, added back
# at the two coarsest levels), from stage 9's weights on stage 9's images and recipe. Why: the
# held-out renderer's misses after stage 9 were found only in stretches (20-46 % of the seam's
# pixels above threshold, the rest under 0.25): the U-Net judges each 40-80 px stretch alone.
# The branch starts at zero, so training begins from stage 9's very output.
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
