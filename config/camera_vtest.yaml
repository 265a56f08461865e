# camera_info for OpenCV's vtest.avi (768x576, 10 fps). The video comes without a calibration:
# this is a PLAUSIBLE pinhole, not a measured one -- principal point at the image centre, square
# pixels, no distortion, and a focal length of 665 px, i.e. a ~60 degree horizontal field of
# view (fx = 384 / tan(30 deg)), typical of a fixed surveillance camera. Calibrate your own
# camera with camera_calibration and pass its YAML as camera_info:=... instead.
image_width: 768
image_height: 576
camera_name: vtest
camera_matrix:
  rows: 3
  cols: 3
  data: [665.0, 0.0, 384.0, 0.0, 665.0, 288.0, 0.0, 0.0, 1.0]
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
  data: [665.0, 0.0, 384.0, 0.0, 0.0, 665.0, 288.0, 0.0, 0.0, 0.0, 1.0, 0.0]
