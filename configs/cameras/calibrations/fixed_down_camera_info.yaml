# ROS camera_info YAML as camera_calibration writes it (example numbers: a 1280x720 fisheye).
image_width: 1280
image_height: 720
camera_name: down_camera
camera_matrix:
  rows: 3
  cols: 3
  data: [455.2, 0.0, 640.3, 0.0, 455.0, 361.1, 0.0, 0.0, 1.0]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [0.021, -0.006, 0.0013, -0.0004]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [455.2, 0.0, 640.3, 0.0, 0.0, 455.0, 361.1, 0.0, 0.0, 0.0, 1.0, 0.0]
