# Refiner-only training from stage 13 with crops twice as long (refiner.train_length 256 columns,
# 280-560 image px; half the crops a batch, the same pixels a step), otherwise stage 13's recipe
# (configs/train_seam_refiner_local.yaml). Why: inference runs the refiner on crops spanning the
# seam's whole line across the image (190-690 columns), training on 128-column stretches of it,
# and the row contexts (refine.StripContext) summarise each row over the whole crop; the shipped
# refiner's masks depend on that span (its last pass cut into 128-column tiles moves AP90 on four
# fresh sets by -0.025..+0.012).
# Stage 17, measured and not shipped: 62 min from stage 13 (17,392 refiner steps, 2 threads,
# on train2 / hard / alt0 / partly0 / partly1 as make train-default renders them), AP50 / AP90
# stage 13 -> 17: fresh 9090 1.000 / 0.842 -> 1.000 / 0.840; 5151 1.000 / 0.835 -> 1.000 / 0.855;
# 5252 1.000 / 0.798 -> 1.000 / 0.778; the bench's 200 0.990 / 0.806 -> 0.980 / 0.815: the same
# +-0.02 as every refiner change since stage 13.
architecture: mobilenet_v3_fpn_cpu
seed: 43
batch_size: 4
warmup_steps: 100
init_lr_scale: 0.25
refiner_fraction: 1.0
refiner_lr: 0.0015
refiner_batch: 4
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
  train_length: 256
augment:
  repaint_p: 0.25
  redraw_p: 0.3
  redraw_even_p: 0.6
