# Defaults of the rescue_vslam nodes' private parameters that are not pipeline parameters
# (those -- model_path, min_conf, classes, grid sizes, weights, start_px -- come from
# config/rescue.yaml and can be set as private params of the same names, or through a YAML
# file in the private param `config`). A launch file or `rosrun ... _key:=value` overrides
# any of these; an unknown private param or a value of the wrong type stops the node with a
# ROS fatal error naming it. Topic names are relative (DESIGN §5): remap them, or push the
# nodes into a namespace per robot.

camera_node:
  # A V4L2 device index ("0"), a video file or a folder of images (sorted by name).
  source: "0"
  # camera_info YAML (as camera_calibration writes); "" = uncalibrated (K all zeros).
  camera_info: ""
  # Optical frame of the images (header.frame_id).
  frame_id: camera_optical
  # Frames per second; 0 = the file's own fps (10 for an image folder, 30 for a device).
  rate: 0.0
  # Start again at the first frame when a file or folder ends (else the node ends).
  loop: false
  # Stop after this many frames (0 = all).
  max_frames: 0
  # Before the first frame, wait until these nodes subscribe to camera/image_raw (each node
  # subscribes once it is ready, e.g. the detector after loading its model) and at least
  # wait_subscribers connections are up, at most wait_timeout seconds. [] and 0 = start at once.
  wait_nodes: []
  wait_subscribers: 0
  wait_timeout: 30.0
  # After the last frame, keep the node up this long so the last frames get through the
  # pipeline before a required="true" camera ends the launch.
  end_delay: 2.0
  # V4L2 only: requested capture size (0 = the driver's default).
  width: 0
  height: 0
  # Publish a static transform base_frame -> frame_id from `mount` ([x, y, z, roll, pitch,
  # yaw], metres and radians) when base_frame is set ("" = none; use your URDF instead).
  base_frame: ""
  mount: [0.0, 0.0, 0.0, -1.5707963, 0.0, -1.5707963]

slam_node:
  # Calibration (KITTI calib.txt or camera_info YAML); "" = take K from camera/camera_info.
  calibration: ""
  # Fixed frame of the map and of slam/path.
  map_frame: map
  # Child frame of the broadcast transform: "" = the images' frame (map -> camera). Set it
  # to the robot's base frame (with a static base -> camera transform on tf) to publish
  # map -> base instead, so that map -> base -> camera stays one tree.
  published_frame: ""
  # Publish slam/map_points every N-th frame (the cloud is the biggest message).
  cloud_every: 5
  # Keep at most this many poses in slam/path (0 = all).
  path_length: 0
  # Extra keys for the SLAM library's parameters (a YAML file; "" = the library defaults).
  slam_config: ""

detector_node:
  # Subscriber's TCP buffer: large, so a whole image fits and stale ones are dropped.
  buff_size: 16777216
  # Publish detections/image (sector overlay) only while someone subscribes.
  overlay: true

planner_node:
  # Obstacle mask image (non-zero = obstacle, the frame's size); "" = none. A mask published
  # on planner/mask (mono8 or bgr8) replaces it from then on.
  mask: ""
  # Scale a mask of another size to the frame (else that is an error).
  resize_mask: false
  # Frame of planner/occupancy, cost_field, path and markers: "" = the image's frame. The grid
  # is a plane `grid_depth` metres in front of the camera, `grid_resolution` metres per cell.
  grid_frame: ""
  grid_resolution: 0.1
  grid_depth: 3.0
  buff_size: 16777216

recorder_node:
  # Output folder (created): annotated.mp4, recommendations.csv, reference/frame_NNNNNN/.
  out_dir: out/ros
  # Video fps; 0 = the camera's (param camera/fps set by camera_node), else 10.
  fps: 0.0
  # Frames the run will have, for the five reference frames at 0/25/50/75/100 %; 0 = the
  # camera's (param camera/frame_count set by camera_node for files and folders); when that
  # is unknown too, a reference frame every `reference_every` frames.
  frame_count: 0
  reference_every: 100
  write_video: true
  # Frames waiting to be written (each is one image): beyond it the oldest is dropped.
  queue_size: 100
  buff_size: 67108864
