# Defaults of the rescue_vslam nodes' private parameters that are not pipeline parameters
# (those -- model_path, min_conf, classes, grid sizes, weights, start_px -- come from
# config/rescue.yaml and can be set as private params of the same names, or through a YAML
# file in the private param `config`; slam_node takes the keys of config/slam.yaml likewise,
# or a file in `slam_config`). A launch file or `rosrun ... _key:=value` overrides any of
# these; an unknown private param or a bad value stops the node with a ROS fatal error naming
# it. Topic names are relative (docs/interfaces.md §5): remap them, or push the nodes into a
# namespace per robot.
# Written from the declarations in src/rescue_vslam/params/schema.py (type, range, default and
# meaning of every key): change a key there, then `./rescue env python -m
# rescue_vslam.params.schema` rewrites this file (a test checks that the two agree).

camera_node:
  # A V4L2 device index ("0"), a video file or a folder of images (sorted by name)
  source: '0'               # a non-empty string
  # camera_info YAML (as camera_calibration writes); "" = uncalibrated (K all zeros)
  camera_info: ''           # a string
  # Calibration URL, file:///path or package://pkg/path ("" = camera_info). Wins over
  # camera_info. The set_camera_info service (camera_calibration's commit) writes the new
  # calibration there and publishes it at once; without a URL it writes to the camera_info file,
  # else to $ROS_HOME/camera_info/camera.yaml. A URL whose file does not exist yet is an
  # uncalibrated camera (said once), not an error.
  camera_info_url: ''       # a string
  # Optical frame of the images (header.frame_id)
  frame_id: camera_optical  # a non-empty string
  # Frames per second; 0 = the file's own fps (10 for an image folder, 30 for a device)
  rate: 0.0                 # a number >= 0
  # Start again at the first frame when a file or folder ends (else the node ends)
  loop: false               # true or false
  # Stop after this many frames (0 = all)
  max_frames: 0             # an integer >= 0
  # Before the first frame, wait until these nodes subscribe to camera/image_raw. Each node
  # subscribes once it is ready, e.g. the detector after loading its model. [] and
  # wait_subscribers 0 = start at once.
  wait_nodes: []            # a list of non-empty strings
  # ... and until at least this many connections are up
  wait_subscribers: 0       # an integer >= 0
  # ... but at most this many seconds
  wait_timeout: 30.0        # a number >= 0
  # After the last frame, keep the node up this long (seconds). So the last frames get through
  # the pipeline before a required="true" camera ends the launch.
  end_delay: 2.0            # a number >= 0
  # V4L2 only: requested capture width (0 = the driver's default)
  width: 0                  # an integer >= 0
  # V4L2 only: requested capture height (0 = the driver's default)
  height: 0                 # an integer >= 0
  # Publish a static transform base_frame -> frame_id ("" = none). Use your URDF instead where
  # you have one.
  base_frame: ''            # a string
  # That transform: [x, y, z, roll, pitch, yaw], metres and radians
  mount: [0.0, 0.0, 0.0, -1.5707963, 0.0, -1.5707963] # a list of 6 numbers

slam_node:
  # Calibration (KITTI calib.txt or camera_info YAML); "" = K from camera/camera_info
  calibration: ''           # a string
  # Fixed frame of the map and of slam/path
  map_frame: map            # a non-empty string
  # Child frame of the broadcast transform: "" = the images' frame (map -> camera). Set it to
  # the robot's base frame (with a static base -> camera transform on tf) to publish map -> base
  # instead, so that map -> base -> camera stays one tree.
  published_frame: ''       # a string
  # REP-105: the odometry's frame; set: publish map -> odom ("" = no odometry). With wheel
  # odometry publishing odom -> base_link, map -> odom is SLAM's camera pose composed with the
  # inverse of tf's odom -> camera at the image's stamp, so the tree stays map -> odom ->
  # base_link -> camera. Wins over published_frame.
  odom_frame: ''            # a string
  # How long the odom -> camera lookup waits for tf at the image's stamp (s)
  tf_timeout_s: 0.05        # a number in [0, 1]
  # Folder slam/save writes to; "" = the recorder's current run folder. recorder_node sets the
  # param recorder/run_dir to its run folder (<out_dir>/<stamp>/); slam/save writes
  # keyframes_tum.txt and map_points.ply there and has the recorder write survivors.csv and
  # trajectory_tum.txt.
  save_dir: ''              # a string
  # /diagnostics: SLAM not tracking this long is an ERROR (shorter: a WARN)
  lost_error_s: 5.0         # a number > 0
  # Publish slam/map_points every N-th frame (the cloud is the biggest message)
  cloud_every: 5            # an integer >= 1
  # Keep at most this many poses in slam/path, the latest (0 = all). Bounds the message and its
  # cost on a long mission (3000 = 5 min at 10 fps); 0 lets it grow without end. Older poses
  # leave the message: a subscriber that needs the whole trajectory keeps what it got before.
  path_length: 3000         # an integer >= 0
  # YAML file overriding keys of config/slam.yaml ("" = the library defaults)
  slam_config: ''           # a string
  # mask_people: seconds an image waits for its detections (then: no person boxes). The detector
  # works on the same images; SLAM takes the person boxes of the DetectionArray with the image's
  # stamp when it is there (or comes within this wait), else it goes on without them.
  detections_wait_s: 0.005  # a number in [0, 1]

detector_node:
  # Subscriber's TCP buffer: large, so a whole image fits and stale ones drop
  buff_size: 16777216       # an integer >= 1
  # Publish detections/image (sector overlay), only while someone subscribes
  overlay: true             # true or false
  # /diagnostics: a mean detector time per frame above this is a WARN (ms)
  latency_warn_ms: 500.0    # a number > 0

planner_node:
  # Obstacle mask image (the frame's size); "" = none. Obstacle = a non-zero colour that is
  # opaque (alpha is transparency: alpha below half scale is free). A mask published on
  # planner/mask (mono8/16, bgr8/16, rgb8/16, bgra8/16, rgba8/16, ...) replaces it from then on.
  mask: ''                  # a string
  # Scale a mask of another size to the frame, nearest neighbour. Else a ~mask file of another
  # size is a fatal error, and a planner/mask image of another size makes every frame planned as
  # all blocked, with an ERROR (never as free).
  resize_mask: false        # true or false
  # Frame of planner/occupancy, cost_field, path and markers: "" = the image's. The grid is a
  # plane `grid_depth` metres in front of the camera, `grid_resolution` metres per cell.
  grid_frame: ''            # a string
  # Metres per grid cell
  grid_resolution: 0.1      # a number > 0
  # Metres from the camera to the grid's plane
  grid_depth: 3.0           # a number > 0
  # TCP buffer of the planner/mask subscriber
  buff_size: 16777216       # an integer >= 1
  # Detections planned: rescue (detections) or vision (detections/vision). vision =
  # vision_msgs/Detection2DArray from any detector (detectnet, ultralytics_ros, a tracker); the
  # image size comes from camera/camera_info (or the detections' source_img). min_conf and
  # classes apply to it as to ours.
  input: rescue             # a string of rescue or vision

recorder_node:
  # Each run writes into a new out_dir/<YYYYmmdd-HHMMSS>/; out_dir/latest -> it. The run folder
  # holds annotated.mp4 (annotated.mkv while recording), recommendations.csv, reference/,
  # survivors.csv, trajectory_tum.txt.
  out_dir: out/ros          # a non-empty string
  # Video fps; 0 = the camera's (param camera/fps set by camera_node), else 10
  fps: 0.0                  # a number >= 0
  # Frames the run will have, for the reference frames at 0/25/50/75/100 %. 0 = the camera's
  # (param camera/frame_count set by camera_node for files and folders); when that is unknown
  # too, a reference frame every `reference_every` frames.
  frame_count: 0            # an integer >= 0
  # See frame_count
  reference_every: 100      # an integer >= 1
  # Write annotated.mp4
  write_video: true         # true or false
  # Frames waiting to be written (each is one image): beyond, the oldest is dropped
  queue_size: 100           # an integer >= 1
  # TCP buffer of the image subscriber
  buff_size: 67108864       # an integer >= 1
  # Rewrite survivors.csv and trajectory_tum.txt this often (s), and at the end. Both in
  # out_dir. Each file is written whole and renamed into place, so a run killed at any moment
  # keeps a copy at most this old. 0 = at the end only.
  save_every_s: 5.0         # a number >= 0
  # /diagnostics: free disk below this (MB) in the run's folder is a WARN
  min_free_mb: 500.0        # a number >= 0

survivor_node:
  # Calibration (KITTI calib.txt or camera_info YAML); "" = K from camera/camera_info
  calibration: ''           # a string
  # Images SLAM skipped: their detections get a pose interpolated over gaps up to (s). Between
  # the poses just before and just after the image, when those are at most this far apart; 0 =
  # only the detections of images SLAM tracked (the pose of the same stamp).
  pair_max_gap_s: 0.5       # a number >= 0
  # A detection waits at most this long for its image's pose (s), then is dropped. The poses
  # come with slam/path, every `cloud_every` frames SLAM processes.
  pair_timeout_s: 5.0       # a number > 0
  # Height of a survivor's cylinder in survivors/markers (map units: metres when metric)
  marker_height: 1.7        # a number > 0
  # Its radius (map units)
  marker_radius: 0.25       # a number > 0
  # Detections placed: rescue (detections) or vision (detections/vision). vision =
  # vision_msgs/Detection2DArray from any detector, filtered by min_conf and classes (the image
  # size from camera/camera_info or source_img).
  input: rescue             # a string of rescue or vision

image_decompressor:
  # Subscriber's TCP buffer: large, so a whole image fits and stale ones drop
  buff_size: 16777216       # an integer >= 1
