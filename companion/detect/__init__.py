"""``homing detect``: camera frames -> fiducial markers -> calibrated bearings on Zenoh.

Layout (the same split as the companion: pure parts, sans-IO codecs, a thin shell):

- :mod:`companion.detect.calibration` -- intrinsics (pinhole or fisheye) and their loaders:
  OpenCV ``calibrateCamera`` output written by ``cv::FileStorage``, ROS ``camera_info``
  YAML, or inline in the camera file.
- :mod:`companion.detect.geometry` -- pure: undistortion, the marker centre, the unit ray,
  the per-detection sigma, rotations (quaternions, gimbal -> optical frame).
- :mod:`companion.detect.markers` -- the ArUco / AprilTag detector (OpenCV's aruco module).
- :mod:`companion.detect.pipeline` -- pure: one image -> the bearings of the mapped markers.
- :mod:`companion.detect.attitude` -- pure: attitude history, capture-time interpolation,
  the autopilot-boot-clock -> UNIX offset, GIMBAL_DEVICE_ATTITUDE_STATUS frames.
- :mod:`companion.detect.image_codec` -- sans-IO: the simulator's image message on Zenoh.
- :mod:`companion.detect.camera_file` -- the camera file (``homing detect CAMERA.yaml``).
- :mod:`companion.detect.sources`, :mod:`companion.detect.mavlink_attitude`,
  :mod:`companion.detect.node` -- the I/O shell: frame sources, the MAVLink attitude
  endpoint, the loop that publishes docs/interfaces.md frames and the status.
"""
