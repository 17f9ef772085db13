# Not shipped, kept as the record of a try; superseded by the shipped stages 7-8
# (configs/train_seam_refiner_restyle.yaml, train_seam_refiner_restyle_finish.yaml), which train
# the refiner alone. Tried from stage 6 (models/weights/seam.pt then), detector and refiner,
# with half the seams painted over in a random look (models.seam.augment.repaint_flash) and 40 %
# of them redrawn as a smoother strip along the same line (redraw_flash). Why: on a third,
# independently written renderer (the bench's segment_heldout) the stage-6 model missed 25 of
# 80 seams, mostly strips with straight edges or a flat or dark look, which both training
# renderers never draw. Run as
#   seampath train --data <train2> <hard> <alt> --val <val> --init models/weights/seam.pt
#     --config configs/train_seam_repaint.yaml --minutes 25 --threads 2
# (the sets of stage 6, see seam.json), threshold chosen on tuning 404 + alt 41 (0.706):
# held-out renderer AP50/75/90 0.661/0.552/0.419 -> 0.859/0.780/0.710, but our fresh set
# (seed 9090) 1.000/0.968/0.805 -> 0.970/0.917/0.686. Continued 40 minutes from that run with
# seed 11, init_lr_scale 0.3, repaint_p 0.3, redraw_p 0.25 (threshold 0.731): held-out
# 0.844/0.761/0.609, fresh 0.980/0.949/0.751; still below stage 6 on our own sets, not shipped.
architecture: mobilenet_v3_fpn_cpu
seed: 10
batch_size: 4
det_lr: 0.02
warmup_steps: 100
init_lr_scale: 0.5
refiner_fraction: 0.5
refiner_lr: 0.0015
refiner_batch: 8
refiner_line_p: 0.35
mine_minutes: 0.0  # no re-mining of detections: a short run
checkpoint_minutes: 3.0
freeze_backbone: false
refiner_scale_range: [0.55, 1.1]
augment:
  repaint_p: 0.5
  redraw_p: 0.4
