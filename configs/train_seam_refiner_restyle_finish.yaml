# Stage 8 of models/weights/seam.pt (see its manifest; stage 9 follows): stage 7's recipe
# from stage 7's weights at half its learning rate, with a tenth of the seams repainted and a
# tenth redrawn instead of a third. Why: stage 7 (configs/train_seam_refiner_restyle.yaml) raised
# the held-out renderer's AP50 from 0.66 to 0.80 but lowered our fresh set's AP90 from 0.805 to
# 0.729 and AP75 from 0.968 to 0.948; 20 minutes of this (4,333 refiner steps) gave our sets
# back most of it (fresh 0.990 / 0.959 / 0.798) while the held-out renderer kept AP50 0.756 and
# AP90 0.540 (stage 6: 0.661 / 0.419).
architecture: mobilenet_v3_fpn_cpu
seed: 13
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
  repaint_p: 0.1
  redraw_p: 0.1
