%YAML:1.0
---
# The layout OpenCV's camera_calibration tutorial program writes (out_camera_data.yml);
# these numbers are an example 640x480 webcam, not a real calibration.
image_width: 640
image_height: 480
board_width: 9
board_height: 6
square_size: 25.
fisheye_model: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 612.4, 0., 321.8, 0., 611.9, 238.6, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -0.412, 0.197, 0.0011, -0.0007, -0.051 ]
avg_reprojection_error: 0.24
