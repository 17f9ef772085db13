# Refiner-only training at finer sampling (stage 6 of models/weights/seam.pt, see its manifest):
# stage 4's recipe from stage 5's weights, the refiner's crops sampled at 0.55-1.1x instead of
# 0.75-1.35x. Why: inference's last pass looking at its crop zoomed in (0.7x) sharpened the
# masks of a refiner trained at 0.75-1.35x, so the edges are seen better at finer sampling than
# the refiner had mostly been trained at. Trained there, the last pass runs at 0.8x and 0.65x
# (inference.refine_scales).
architecture: mobilenet_v3_fpn_cpu
seed: 7
batch_size: 4
warmup_steps: 100
init_lr_scale: 0.5
refiner_fraction: 1.0
refiner_lr: 0.0015
refiner_batch: 8
refiner_line_p: 0.35
mine_minutes: 15.0
checkpoint_minutes: 3.0
refiner_scale_range: [0.55, 1.1]
