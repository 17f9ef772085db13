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
cleaning:
  speed_m_s: 0.02
tasks:
  # The order gives the profile: height of its top face above the table and its width (m).
  - {frame_id: 0, corner_index: 0, profile_height_m: 0.0828, profile_width_m: 0.1095}
