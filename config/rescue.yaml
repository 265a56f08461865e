# rescue_vslam detection-and-planning parameters (the paper's defaults).
# Read by the CLI (`./rescue image|video|mission`, `--config` overrides keys) and by the ROS
# nodes (as private params). Unknown keys and bad values are rejected at start, naming the key.
# Written from the declarations in src/rescue_vslam/params/schema.py (type, range, default and
# meaning of every key): change a key there, then `./rescue env python -m
# rescue_vslam.params.schema` rewrites this file (a test checks that the two agree).

# Ultralytics model: any format ultralytics.YOLO loads (.pt, OpenVINO, .onnx, .engine). null =
# the project's default (../shared/models/yolo11n_int8_openvino_model, copied by setup).
model_path: null            # null or a path
# Detections below this confidence are dropped
min_conf: 0.25              # a number in [0, 1]
# COCO class ids kept; [0] = person
classes: [0]                # a non-empty list of integers >= 0
# SHA-256 the model must have (64 hex digits); null = not checked. Checked before anything loads
# the model (a .pt is a pickle and runs code; an export's metadata.yaml is evaluated): a model
# whose hash differs is refused. For a file it is `sha256sum FILE`; for an export folder,
# `./rescue env python -m rescue_vslam.detection.model_hash FOLDER` prints it.
model_sha256: null          # null or a string of 64 hex digits
# Sector grid rows over the frame (A.. top to bottom). At most 100: one label is drawn per
# sector.
grid_rows: 3                # an integer in [1, 100]
# Sector grid columns over the frame (1.. left to right)
grid_cols: 3                # an integer in [1, 100]
# Navigation / occupancy grid rows over the frame. At most 500: the cost field and every
# person's A* visit all rows x cols cells per frame (about 2 s at 500 x 500).
nav_rows: 30                # an integer in [1, 500]
# Navigation / occupancy grid columns over the frame
nav_cols: 30                # an integer in [1, 500]
# Recommendation weight of the confidence. S = w_conf*C + w_path*(1-P) + w_dist*(1-D).
w_conf: 0.6                 # a number >= 0
# Recommendation weight of the A* path length
w_path: 0.3                 # a number >= 0
# Recommendation weight of the pixel distance
w_dist: 0.1                 # a number >= 0
# Robot start pixel [x, y]; null = bottom centre (W/2, H-1)
start_px: null              # null or a list of 2 numbers >= 0
