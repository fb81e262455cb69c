# A camera bolted to the airframe looking straight down, calibrated with ROS's
# camera_calibration (camera_info YAML). Its attitude is the vehicle's (ATTITUDE over
# MAVLink) composed with the mount.
source: /dev/video2
calibration:
  file: calibrations/fixed_down_camera_info.yaml
  format: ros
markers:
  dictionary: apriltag_36h11
  size_m: 1.0
  ids: {10: A, 11: B, 12: C, 13: D}
attitude:
  source: mount
  mavlink_url: udpin:127.0.0.1:14561
  max_age_s: 0.1
  sigma_deg: 0.5                  # the autopilot's attitude error (ATTITUDE)
mount:
  frame: body                     # fixed to the airframe
  roll_deg: 0
  pitch_deg: -90                  # camera x (optical axis) pointing down
  yaw_deg: 0
