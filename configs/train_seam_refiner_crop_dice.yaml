# Refiner-only training from stage 10 with the loss changed (refine.refiner_loss): a Dice per
# crop instead of one over the batch, at weight 1 instead of 0.5, and BCE weighted 2x within a
# pixel of the seam's edges. Why: after stage 10 the fresh set's AP90 is lost on narrow seams
# (< 10 px: a third at IoU 0.9, their edges 0.5-1 px off) and the held-out renderer's AP50 on
# seams found only in stretches; in one Dice over the batch both are diluted by the wide,
# well-found seams beside them. Otherwise stage 10's recipe and sets. 55 minutes of this
# (15,445 refiner steps, 2 threads), stage 10 -> 11 (evaluate_segmenter, threshold chosen again,
# 0.647 -> 0.755): held-out renderer AP50 / AP75 / AP90 0.868 / 0.777 / 0.647 -> 0.940 / 0.879 /
# 0.776 (11 seams lost -> 4); test 303 0.960 / 0.918 / 0.758 -> 0.960 / 0.960 / 0.774; alt 41
# AP90 0.932 -> 0.957; fresh 200 (seed 9090) 1.000 / 0.959 / 0.785 -> 1.000 / 0.959 / 0.786
# (narrow seams at IoU 0.9: 33 % -> 36 %); tuning 404 AP90 0.807 -> 0.784; the bench's 77001
# AP90 0.861 -> 0.827; the 15-minute fine-tune gate 0.980 / 0.970 / 0.860, 1.000 / 0.970 / 0.861,
# 1.000 / 0.960 / 0.868.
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
