# Refiner-only training from stage 10 with the loss changed (refine.refiner_loss): a Dice per
# crop instead of one over the batch, at weight 1 instead of 0.5, and BCE weighted 2x within a
# pixel of the seam's edges. Why: after stage 10 the fresh set's AP90 is lost on narrow seams
# (< 10 px: a third at IoU 0.9, their edges 0.5-1 px off) and the held-out renderer's AP50 on
# seams found only in stretches; in one Dice over the batch both are diluted by the wide,
# well-found seams beside them. Otherwise stage 10's recipe and sets.
architecture: mobilenet_v3_fpn_cpu
seed: 16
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
augment:
  repaint_p: 0.25
  redraw_p: 0.3
  redraw_even_p: 0.6
