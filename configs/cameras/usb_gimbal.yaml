# A USB camera on a MAVLink gimbal (the usual companion-computer set-up, docs/detect.md).
# `homing detect configs/cameras/usb_gimbal.yaml` beside `homing fly MISSION.yaml`.
source: /dev/video0               # or 0, a video file, rtsp://..., a GStreamer pipeline
source_latency_ms: 0              # used only when the driver gives no timestamp
calibration:
  file: calibrations/usb_gimbal_calib.yaml   # what OpenCV's calibration program wrote
  format: opencv
markers:
  dictionary: apriltag_36h11
  size_m: 0.5                     # the printed black square's edge
  refine: contour                 # the default: lines fitted to the edges
  ids: {0: A, 1: B, 2: C}         # tag id -> the mission's landmark id
attitude:
  source: gimbal                  # GIMBAL_DEVICE_ATTITUDE_STATUS (+ ATTITUDE for vehicle-frame yaw)
  mavlink_url: udpin:127.0.0.1:14560   # a second autopilot port or a mavlink-router endpoint
  fallback: none                  # mount: use the fixed mount below while the gimbal is silent
  max_age_s: 0.2
  sigma_deg: 0.2                  # the gimbal's attitude error, added to every sigma_deg
  request_hz: 50
publish_frame: camera             # bearings in the optical frame with q_ned_camera
zenoh:
  mode: peer
  connect: [tcp/127.0.0.1:7447]   # where `homing fly` (or a router) listens
  listen: []
  bearings_key: homing/bearings
  status_key: homing/detect/status
