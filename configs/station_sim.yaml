# The simulated station (the embedded default): `make demo` runs this.
# A frame at a random pose arrives for each of `sim.frames`; the line presents its four corners
# one at a time under the fixed camera; simulated cameras render the scene model, the simulated
# UR5e executes validated paths, and cleaning removes flash where the tool actually passed.
name: sim
cameras:
  fixed: {type: sim}          # datasets.synthetic.cameras.fixed_camera(): 1280x1024, ~1 m up
  wrist: {type: sim}          # 640x480 on the flange, f = 900 px
robot:
  type: sim
  tcp_offset: [0.0, 0.0, 0.15, 0.0, 0.0, 0.0]   # flange -> knife tip (m, rad)
  payload_kg: 1.2
tool:
  type: sim
segmenter:
  type: maskrcnn
  weights: models/weights/seam.pt
  device: cpu
cycle:
  max_passes: 3
  min_locate_confidence: 0.3
  min_seam_score: null        # the model's operating threshold (models/weights/seam.json)
  # after a pass, also look along the located seam line for slivers left (the refiner's
  # mean probability over a piece; on the test and tuning sets 0.85 found no piece on any of
  # 30 clean corners and 87 % of the flash left on 15 half-cleaned ones)
  min_leftover_score: 0.85
  # flash beyond half a cut's lane (2 mm) from the seam's centerline, at least 0.3 mm^2 of
  # it, gets cuts beside the seam cut in the same pass (wide seams and bulges)
  min_side_flash_m2: 3.0e-7
  # after a pass, a detection (90 % of it) within this distance of where the tool already
  # cut is the cut's own trace (the white core of a foiled profile), not flash: not cut
  # again; the sim tool's radius (sim.tool_radius_m)
  swept_half_width_m: 0.0035
  view_height_m: 0.25
  # the first look segments the mean of a 3-frame burst (one exposure, the sensor noise
  # drawn per frame): path RMS max 0.3685 -> 0.2798 mm (seed 7), 0.4475 -> 0.4054 (11),
  # 0.2621 -> 0.2485 (31); a faint white seam's false breaks and bends are noise-driven
  seam_look_frames: 3
cleaning:
  speed_m_s: 0.03
  spacing_m: 0.002
  lead_in_m: 0.006
  lead_out_m: 0.006
  pass_depths_m: [0.0]
  # The vision centerline's noise (sub-pixel at 0.28 mm/px) sets the planner's smoothing: a
  # larger value smooths the seam's real waviness away. Waypoints stay this close to it.
  centerline_noise_m: 0.00005
  path_tolerance_m: 0.00005
sim:
  frames: 20
  seed: 7
  tool_radius_m: 0.0035
  # A cleaning cell keeps its table clear; `cluttered: null` mixes in cluttered tables (rulers,
  # offcuts, slots) as the locator's own benchmark does.
  cluttered: false
  workers: 2                # frames run side by side, one per core
