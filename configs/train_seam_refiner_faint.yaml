# Tried after stage 9 and NOT shipped (models/weights/seam.pt is stage 9): refiner-only training
# with faint seams, stage 9's recipe from stage 9's weights at a lower learning rate, 40 % of the
# repainted seams drawn faint (models.seam.augment.repaint_flash ``faint_p``: the foil's own
# colour, seen only by the shading of a bead lit from one side). Why it was tried: after stage 9,
# 10 of the held-out renderer's 12 missed seams differed from the foil around them by under 17
# grey levels on average; every seam repaint_flash drew before differed by at least 14. 25
# minutes of it (from stage 9's run weights): held-out renderer AP50/75/90 0.845/0.731/0.610
# -> 0.847/0.715/0.612 (13 missed), our fresh set (seed 9090) 0.990/0.959/0.746 ->
# 0.990/0.948/0.778 (AP75 under its 0.95 target): no gain where it was aimed.
architecture: mobilenet_v3_fpn_cpu
seed: 15
batch_size: 4
warmup_steps: 100
init_lr_scale: 0.25
refiner_fraction: 1.0
refiner_lr: 0.0015
refiner_batch: 8
refiner_line_p: 0.35
mine_minutes: 15.0
checkpoint_minutes: 3.0
refiner_scale_range: [0.55, 1.1]
augment:
  repaint_p: 0.3
  repaint_faint_p: 0.4
  redraw_p: 0.2
  redraw_even_p: 0.6
