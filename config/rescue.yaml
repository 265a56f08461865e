# rescue_vslam detection-and-planning parameters (the paper's defaults).
# Read by the CLI (`./rescue image|video`, `--config` overrides keys) and by the ROS nodes
# (as private params). Unknown keys and bad values are rejected at start, naming the key.

# Ultralytics model: any format ultralytics.YOLO loads (.pt, OpenVINO folder, .onnx, .engine).
# null = the project's default (../shared/models/yolo11n_int8_openvino_model, copied by setup).
model_path: null
# Detections below this confidence are dropped (0..1).
min_conf: 0.25
# COCO class ids kept; [0] = person.
classes: [0]
# Sector grid over the frame: rows A.. top to bottom, columns 1.. left to right.
grid_rows: 3
grid_cols: 3
# Navigation / occupancy grid over the frame.
nav_rows: 30
nav_cols: 30
# Recommendation weights: S = w_conf*C + w_path*(1-P) + w_dist*(1-D).
w_conf: 0.6
w_path: 0.3
w_dist: 0.1
# Robot start pixel [x, y]; null = bottom centre (W/2, H-1).
start_px: null
