# The real station's template: copy it, fill in the robot's IP, the camera files from
# `seampath calibrate ...`, the tool's serial port and the corners to clean.
name: ur5e-cell-1
cameras:
  fixed:
    type: opencv
    source: 0                              # /dev/video0, or a GigE stream URL
    camera_file: configs/cameras/fixed.yaml   # intrinsics + base_from_camera
    timeout_s: 2.0
  wrist:
    type: opencv
    source: 1
    camera_file: configs/cameras/wrist.yaml   # intrinsics + flange_from_camera
    timeout_s: 2.0
robot:
  type: ur_rtde
  host: 192.168.1.10
  tcp_offset: [0.0, 0.0, 0.15, 0.0, 0.0, 0.0]
  payload_kg: 1.2
  limits:
    max_tcp_speed_m_s: 0.25
tool:
  type: serial
  port: /dev/ttyUSB0
  baudrate: 115200
segmenter:
  type: maskrcnn
  weights: models/weights/seam.pt
  device: auto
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
  # again; your tool's cutting radius
  swept_half_width_m: 0.0035
  view_height_m: 0.25         # wrist camera above the top face: ~0.28 mm/px
  seam_look_frames: 3         # frames averaged on the first look (~0.1 s more at 30 fps)
cleaning:
  speed_m_s: 0.02             # start slow on a real cell; the sim runs 0.03
  spacing_m: 0.002
  lead_in_m: 0.006
  lead_out_m: 0.006
  pass_depths_m: [0.0]        # one pass flush with the top face
  approach_height_m: 0.03
  # The vision centerline's noise sets the planner's smoothing; waypoints stay this close to
  # the smoothed centerline. Raise both if the real wrist camera is coarser than 0.3 mm/px.
  centerline_noise_m: 0.00005
  path_tolerance_m: 0.00005
  heading: hold               # a round spindle keeps the wrist's heading; a blade: travel
tasks:
  # The order gives the profile: height of its top face above the table and its width (m).
  - {frame_id: 0, corner_index: 0, profile_height_m: 0.0828, profile_width_m: 0.1095}
