# Refiner-only training with restyled seams (stage 7 of models/weights/seam.pt, see its manifest):
# stage 6's recipe from stage 6's weights on stage 6's images, with 35 % of the seams in a crop
# painted in another look (models.seam.augment.repaint_flash: colour, profile across the strip,
# texture, edge softness) and 30 % inpainted and redrawn as a smoother strip along the same line
# (redraw_flash: centre wavering 0-1.5 px). Why: on an independently written renderer the
# stage-6 model missed straight, evenly wide seams, bright ones included; both our renderers
# draw wandering, blobby flash, and the refiner learnt that two straight parallel edges are a
# wall edge or a groove. Mixing stage 6's detector with refiners trained with and without these
# augmentations showed the refiner decides both the gain there and the loss on our own sets,
# so the detector is left as it is (stage 6's detector with a restyle-trained refiner: held-out
# AP50 0.831; the restyle-trained detector with stage 6's refiner: 0.650). 55 minutes of this
# (11,014 refiner steps): held-out renderer AP50/75/90 0.661/0.552/0.419 -> 0.804/0.752/0.639,
# our fresh set (seed 9090) 1.000/0.968/0.805 -> 0.990/0.948/0.729; stage 8 follows.
architecture: mobilenet_v3_fpn_cpu
seed: 12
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
augment:
  repaint_p: 0.35
  redraw_p: 0.3
