# camera_info of KITTI odometry sequence 06, left grey camera (cam0), from the sequence's
# calib.txt P0 line (rectified images: no distortion), in the format camera_calibration writes.
image_width: 1226
image_height: 370
camera_name: kitti06_cam0
camera_matrix:
  rows: 3
  cols: 3
  data: [707.0912, 0.0, 601.8873, 0.0, 707.0912, 183.1104, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [707.0912, 0.0, 601.8873, 0.0, 0.0, 707.0912, 183.1104, 0.0, 0.0, 0.0, 1.0, 0.0]
