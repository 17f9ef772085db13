# Refiner-only training continued (stage 4 of models/weights/seam.pt, see its manifest): stage 3's
# recipe at half its learning rate, from stage 3's weights, on stage 3's images plus a second
# hard set (`seampath synth wrist --negatives 0.3 --partly-cleaned 0.5`, another seed): stage 3's
# loss was still falling when its budget ran out, and seams after an imperfect pass (slivers
# beside a knife trace) were still segmented worst.
architecture: mobilenet_v3_fpn_cpu
seed: 4
batch_size: 4
warmup_steps: 100
init_lr_scale: 0.5
refiner_fraction: 1.0
refiner_lr: 0.0015
refiner_batch: 8
refiner_line_p: 0.35
mine_minutes: 15.0
checkpoint_minutes: 3.0
# the refiner's crop scales this stage was trained at (before stage 6 zoomed in)
refiner_scale_range: [0.75, 1.35]
