"""Every configuration key of the project, declared once (type, range, default, meaning):

- :class:`Config`, the detection-and-planning pipeline (config/rescue.yaml; the paper's
  MODEL_PATH ... W_DIST, docs/interfaces.md §1);
- :class:`SlamParams`, the monocular ORB SLAM (config/slam.yaml);
- one class per node for its section of config/ros.yaml (:data:`NODE_SECTIONS`).

config/*.yaml are written from these declarations (``python -m rescue_vslam.params.schema``
rewrites them; a test checks they are the same), so the files document every key; they stay
the defaults layer that :mod:`rescue_vslam.params.loader` reads first.
"""

import os
import sys
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple, Type

from rescue_vslam.params.spec import Section, key, render_yaml
from rescue_vslam.paths import package_file

# Upper bounds of the grid sizes, so that a typo (30000) is a one-line error, not a frame that
# takes minutes: the Dijkstra cost field and each person's A* run in Python over nav_rows x
# nav_cols cells, about 1.4 s and 0.6 s per frame at 500 x 500 on the 2-core machine (2026-12-16;
# the time grows with the cell count), and one label is drawn per sector.
MAX_NAV_CELLS = 500
MAX_SECTORS = 100
_NAV_LIMIT = ("At most %d: the cost field and every person's A* visit all rows x cols cells "
              "per frame (about 2 s at 500 x 500)." % MAX_NAV_CELLS)
_SECTOR_LIMIT = "At most %d: one label is drawn per sector." % MAX_SECTORS

_WRITTEN_FROM = """\
Written from the declarations in src/rescue_vslam/params/schema.py (type, range, default and
meaning of every key): change a key there, then `./rescue env python -m
rescue_vslam.params.schema` rewrites this file (a test checks that the two agree)."""


@dataclass(frozen=True)
class Config(Section):
    """The detection-and-planning pipeline (config/rescue.yaml, docs/interfaces.md §1)."""

    model_path: Optional[str] = key(
        None, "Ultralytics model: any format ultralytics.YOLO loads (.pt, OpenVINO, .onnx, "
              ".engine)", path=True,
        note="null = the project's default (../shared/models/yolo11n_int8_openvino_model, copied "
             "by setup).")
    min_conf: float = key(0.25, "Detections below this confidence are dropped", lo=0, hi=1)
    classes: List[int] = key([0], "COCO class ids kept; [0] = person", lo=0, min_length=1)
    model_sha256: Optional[str] = key(
        None, "SHA-256 the model must have (64 hex digits); null = not checked",
        pattern="[0-9a-fA-F]{64}", pattern_doc="64 hex digits",
        note="Checked before anything loads the model (a .pt is a pickle and runs code; an "
             "export's metadata.yaml is evaluated): a model whose hash differs is refused. For "
             "a file it is `sha256sum FILE`; for an export folder, `./rescue env python -m "
             "rescue_vslam.detection.model_hash FOLDER` prints it.")
    grid_rows: int = key(3, "Sector grid rows over the frame (A.. top to bottom)", lo=1,
                         hi=MAX_SECTORS, note=_SECTOR_LIMIT)
    grid_cols: int = key(3, "Sector grid columns over the frame (1.. left to right)", lo=1,
                         hi=MAX_SECTORS)
    nav_rows: int = key(30, "Navigation / occupancy grid rows over the frame", lo=1,
                        hi=MAX_NAV_CELLS, note=_NAV_LIMIT)
    nav_cols: int = key(30, "Navigation / occupancy grid columns over the frame", lo=1,
                        hi=MAX_NAV_CELLS)
    w_conf: float = key(0.6, "Recommendation weight of the confidence", lo=0,
                        note="S = w_conf*C + w_path*(1-P) + w_dist*(1-D).")
    w_path: float = key(0.3, "Recommendation weight of the A* path length", lo=0)
    w_dist: float = key(0.1, "Recommendation weight of the pixel distance", lo=0)
    start_px: Optional[List[float]] = key(
        None, "Robot start pixel [x, y]; null = bottom centre (W/2, H-1)", lo=0, length=2)


@dataclass(frozen=True)
class SlamParams(Section):
    """The monocular ORB SLAM (config/slam.yaml): ``params.orb_features`` ..."""

    orb_features: int = key(
        2000, "keypoints kept per frame", lo=100,
        group="features (ORB over a scale pyramid, spread over the image by a grid)")
    orb_scale_factor: float = key(1.2, "pyramid scale step", lo=1, hi=2, lo_open=True)
    orb_levels: int = key(8, "pyramid levels", lo=1)
    orb_fast_threshold: int = key(
        12, "FAST threshold (low: the grid then keeps the best per cell)", lo=1)
    grid_cell_px: int = key(32, "cell size of the keypoint distribution grid", lo=8)
    orb_patch_size: int = key(
        31, "descriptor patch", lo=5,
        note="OpenCV: 31 takes ORB's learned test pattern, any other size a random one. The "
             "vocabulary must be trained on the same: vocabularies for 31 and 23 are shipped. "
             "23 with edge 14 is more accurate on KITTI copies but makes more map points: 12 "
             "against 19 fps on the clip (README, SLAM).")
    orb_edge_threshold: int = key(
        19, "no keypoint nearer a pyramid level's edge than this (px at that level)", lo=3)

    init_min_matches: int = key(
        100, "matches needed to try", lo=8,
        group="initialisation (two views, homography vs essential matrix)")
    init_min_points: int = key(60, "triangulated points needed to accept", lo=8)
    init_min_parallax_deg: float = key(
        1.0, "median parallax of the triangulated points", lo=0, hi=90)
    init_homography_ratio: float = key(
        0.45, "R_H = S_H / (S_H + S_F) above this picks the homography", lo=0, hi=1)
    init_min_consistent: float = key(
        0.5, "share of the model's inliers the chosen motion must explain", lo=0, hi=1)
    init_agreement_translation_deg: float = key(
        30.0, "translation agreement of the fundamental and 5-point essential matrices",
        lo=0, hi=180,
        note="The fundamental matrix's and the 5-point essential matrix's motions must agree "
             "this well (translation and rotation), else the start waits a frame.")
    init_agreement_rotation_deg: float = key(
        3.0, "rotation agreement of the fundamental and 5-point essential matrices",
        lo=0, hi=180)
    init_consecutive_five_point: bool = key(
        True, "on a disagreement, take the 5-point motion if it held since the frame before",
        note="Where the fundamental matrix's and the 5-point motions disagree: against the "
             "same reference, this frame's and the previous frame's 5-point "
             "motions agree (init_agreement_*) and their fundamental-matrix motions do not: "
             "the estimate that holds from frame to frame is the one the matches support, the "
             "one that jumps is RANSAC's noise. On a forward walk the fundamental matrix is "
             "often the wrong one (translation 60-120 deg off) and the start waited 30+ "
             "frames. false: a disagreement always waits.")
    init_max_reference_age: int = key(20, "frames before the reference frame is replaced", lo=1)
    metric_depth_prior: Optional[float] = key(
        None, "metres of median scene depth (null: map scaled to median depth 1)", lo=0,
        lo_open=True)
    camera_height_m: Optional[float] = key(
        None, "camera height above the floor in metres: makes the map metric (null: off)",
        lo=0, lo_open=True,
        note="The ground plane is fitted to the map points below the cameras and the scale set "
             "so the camera stands this high above it (KITTI: 1.65). docs/interfaces.md §6.")
    mask_people: bool = key(
        True, "keypoints inside person boxes are not used (where boxes are given)",
        note="People move: their keypoints would pull the pose and enter the map. The mission "
             "runs the detector first on each frame and gives SLAM its boxes.")

    match_max_hamming: int = key(
        80, "descriptor distance accepted when searching by projection", lo=1,
        group="matching and tracking")
    match_ratio: float = key(
        0.8, "best/second-best ratio (initialisation, relocalisation, loops)", lo=0, hi=1,
        lo_open=True)
    search_radius_motion: float = key(
        15.0, "px, search window around points predicted by the motion model", lo=0, hi=1000,
        lo_open=True)
    search_radius_local: float = key(
        4.0, "px, search window for the local map after the first pose fix", lo=0, hi=1000,
        lo_open=True)
    pose_from_seasoned_points: bool = key(
        True, "final pose fit to points seen by >= 3 keyframes (if >= min_tracked_points)")
    min_tracked_points: int = key(30, "fewer inliers than this: the frame is lost", lo=6)
    reloc_min_inliers: int = key(30, "PnP RANSAC inliers to accept a relocalisation", lo=6)
    hold_centre_in_turns: bool = key(
        True, "a turn on the spot tracked with a step nothing else shows keeps the last centre",
        note="Checked on frames turned by at least 1 degree since the previous one. When the "
             "tracked translation moves the tracked points' pixels by 6 px or more (twice "
             "the rotation test's 3 px), the motion model predicted a step that moves them "
             "by less than 3 px (the camera standing or turning on the spot; none after a "
             "relocalisation), and a rotation about the camera centre alone explains the "
             "two frames' matches (the infinite homography), the step is in neither the "
             "views nor the motion (it comes of tracking a turn on few points) and would "
             "become a false baseline for the keyframes made in the turn: the frame takes "
             "the previous centre and the views' rotation. A step the motion model predicts "
             "(walking on through a turn) stands even where a rotation mimics it (bas-relief: "
             "a sideways step before a flat wall); a far scene is left alone.")
    reset_when_lost_keyframes: int = key(
        5, "lost with this many keyframes or fewer and not relocalised: reset", lo=0,
        note="The young map is dropped and SLAM starts again from this frame (ORB-SLAM's "
             "reset); 0 = never.")
    new_map_when_lost: Optional[bool] = key(
        None, "lost, not relocalised, not reset: a new map chained on (null: with camera height)",
        note="Lost frames are held on (turned by the rotation alone when that explains them, "
             "else moved on at the last velocity) until a new two-view start; the new map "
             "starts at that pose. Its scale: with camera_height_m, measured from the floor "
             "near the join; without, that of the same cruising speed, a guess. null (the "
             "default) turns it on only where the scale is measured: on rescue scenario seeds "
             "0, 7, 11 and 21 the offline mission then finds 11 of 16 standing people once, "
             "against 3 when a turn on the spot loses the map for the rest of the run; on the "
             "evaluation set (no camera height) the guessed scale raises the ATE 0.3 -> 2 % of "
             "path. A floor must lie at least its candidates' margin under the cameras: a "
             "tilted layer just under them once chained a live map 450x too large "
             "(experiments.md, 2026-12-22).")

    kf_max_translation: float = key(
        0.08, "translation since last keyframe, in units of median scene depth", lo=0,
        lo_open=True, group="keyframes")
    kf_max_rotation_deg: float = key(
        5.0, "rotation since last keyframe", lo=0, hi=180, lo_open=True)
    kf_min_tracked_ratio: float = key(
        0.8, "tracked points / points of the reference keyframe", lo=0, hi=1)
    kf_max_frames: int = key(10, "at most this many frames between keyframes", lo=1)
    kf_min_frames: int = key(
        2, "at least this many frames between keyframes, unless the track is weak", lo=1,
        note="Weak: < 2 x min_tracked_points. The last keyframe's local BA is still running "
             "on the next frame (ORB-SLAM: none while mapping is busy).")
    kf_min_frames_from: int = key(
        5, "... once this many keyframes have been made (a young map takes every one)", lo=0)

    covisible_keyframes: int = key(
        8, "keyframes whose points form the local map", lo=1,
        group="local mapping and bundle adjustment")
    triangulation_neighbours: int = key(
        3, "covisible keyframes to triangulate new points with", lo=1)
    min_triangulation_parallax_deg: float = key(
        0.8, "parallax a new point needs", lo=0, hi=90)
    triangulation_max_hamming: int = key(
        50, "descriptor distance for a new point's match (ORB-SLAM's TH_LOW)", lo=1)
    triangulation_ratio: float = key(
        0.6, "best/second best among the candidates on the epipolar line", lo=0, hi=1,
        lo_open=True)
    ba_window: int = key(
        7, "keyframes optimised by local BA (the new one and its best covisible)", lo=2)
    ba_fixed: int = key(3, "other keyframes seeing the window's points, held fixed", lo=1)
    ba_solver: str = key(
        "schur", "what solves local and global BA", pattern="schur|gtsam",
        pattern_doc="schur or gtsam",
        note="schur: Levenberg-Marquardt on the reduced camera system in numpy (the points' 3x3 "
             "blocks solved out, then the free poses); gtsam: GTSAM's Levenberg-Marquardt on the "
             "factor graph. The same cost, schedule and stopping rule, so the same optimum "
             "(poses agree to 1e-6); schur takes 2-3x less time.")
    ba_iterations: int = key(10, "Levenberg-Marquardt iterations", lo=1)
    ba_first_pass_iterations: int = key(
        5, "of those, the ones with every observation", lo=0,
        note="The rest run without the observations then beyond chi2(2, 0.95), as ORB-SLAM's "
             "local BA (0: one round). Also in the BA at initialisation and at the end (there: "
             "5 of 20).")
    ba_min_relative_decrease: float = key(
        0.001, "a round ends once an iteration lowers the cost by less than this share", lo=0,
        hi=1,
        note="GTSAM's relative error tolerance (either solver); 0: only once the cost stops "
             "falling.")
    ba_huber_px: float = key(
        2.45, "Huber threshold on reprojection error (sqrt(chi2(2, 0.95)))", lo=0, hi=1000,
        lo_open=True)
    redundant_kf_ratio: float = key(
        0.9, "a keyframe whose points are seen this often elsewhere is culled", lo=0, hi=1,
        lo_open=True)

    loop_closure: bool = key(
        True, "detect and close loops", group="loop closure (bag of words + Sim(3) + pose graph)")
    vocabulary: Optional[str] = key(
        None, ".npz of binary words; null: the vocabulary shipped in the package", path=True)
    loop_min_keyframe_gap: int = key(
        10, "candidates must be at least this many keyframes older", lo=1)
    loop_min_score: float = key(
        0.02, "BoW similarity a candidate needs (L1 score, 0..1)", lo=0, hi=1)
    loop_consistency: int = key(2, "consecutive keyframes that must agree on a loop", lo=1)
    loop_min_inliers: int = key(30, "Sim(3) RANSAC inliers to accept a loop", lo=6)
    loop_consistent_rotation_deg: float = key(
        2.0, "a loop's Sim(3) turning the keyframe less than this (and the next two) is linked",
        lo=0,
        note="A loop whose Sim(3) turns the current keyframe less than this, shifts it less "
             "than loop_consistent_translation and rescales less than loop_consistent_scale "
             "agrees with the map: it is linked (the loop side's points fused into the "
             "current keyframe's neighbourhood, nothing moved; local and final BA absorb the "
             "rest), not corrected. A correction bends the whole map through the pose graph, "
             "so it is kept for what a keyframe step (kf_max_rotation_deg, "
             "kf_max_translation) does not already leave to the local BA.")
    loop_consistent_translation: float = key(
        0.05, "... and shifting its centre less than this share of its median scene depth",
        lo=0)
    loop_consistent_scale: float = key(
        0.05, "... and rescaling by less than this (|log s|)", lo=0)
    loop_consistent_inlier_ratio: float = key(
        0.5, "a loop is linked too when the map as it is explains this share of its inliers",
        lo=0, hi=1, lo_open=True,
        note="Reprojection in both keyframes with no correction against the Sim(3)'s: then "
             "the matches cannot tell a correction from none (a Sim(3) fitted to the poor "
             "depths of a wall seen from afar), and nothing is moved.")
    loop_confirmations: int = key(
        2, "covisible neighbours that must see the loop where a correction puts them", lo=0,
        note="Each must match loop_min_inliers of the loop side's points at its pose moved by "
             "the Sim(3). A correction is then kept only if the whole map's robust "
             "reprojection cost (every observation, the fused ones included) is lower after "
             "it than before; else it is rolled back and the map restored exactly.")

    final_global_ba: bool = key(
        True, "bundle adjustment of all keyframes and points once the run ends",
        group="end of a run")
    final_frame_refinement: bool = key(
        True, "then every other tracked frame's pose re-fitted to the final map")

    threaded: bool = key(
        True, "feature extraction and bundle adjustment beside tracking", group="execution",
        note="Features of the next image extracted in a second thread while this one is "
             "tracked, and bundle adjustment in a worker process (GTSAM holds the GIL), fed by "
             "a background thread; false: everything in the caller's thread, one step after "
             "the other (deterministic, tests).")
    local_mapping_thread: bool = key(
        False, "local mapping and loop detection in a thread of their own too",
        note="Local mapping: triangulation, fusion, culling. Off by default: under the GIL that "
             "thread bought no frame rate on 2 cores but left tracking on a map one keyframe "
             "behind (see README, SLAM benchmark).")
    ba_apply_delay_frames: int = key(
        1, "threaded: frames tracked while a keyframe's local BA runs", lo=0,
        note="Then its result goes into the map (waiting for it if need be) before the next "
             "frame: results land at fixed points, so runs do not depend on thread timing. "
             "0 = before the very next frame.")


@dataclass(frozen=True)
class CameraNodeParams(Section):
    """camera_node's private params (config/ros.yaml's camera_node)."""

    source: str = key(
        "0", "A V4L2 device index (\"0\"), a video file or a folder of images (sorted by name)",
        nonempty=True)
    camera_info: str = key(
        "", "camera_info YAML (as camera_calibration writes); \"\" = uncalibrated (K all zeros)")
    camera_info_url: str = key(
        "", "Calibration URL, file:///path or package://pkg/path (\"\" = camera_info)",
        note="Wins over camera_info. The set_camera_info service (camera_calibration's "
             "commit) writes the new calibration there and publishes it at once; without a "
             "URL it writes to the camera_info file, else to "
             "$ROS_HOME/camera_info/camera.yaml. A URL whose file does not exist yet is an "
             "uncalibrated camera (said once), not an error.")
    frame_id: str = key("camera_optical", "Optical frame of the images (header.frame_id)",
                        nonempty=True)
    rate: float = key(
        0.0, "Frames per second; 0 = the file's own fps (10 for an image folder, 30 for a device)",
        lo=0)
    loop: bool = key(
        False, "Start again at the first frame when a file or folder ends (else the node ends)")
    max_frames: int = key(0, "Stop after this many frames (0 = all)", lo=0)
    wait_nodes: List[str] = key(
        [], "Before the first frame, wait until these nodes subscribe to camera/image_raw",
        nonempty=True,
        note="Each node subscribes once it is ready, e.g. the detector after loading its model. "
             "[] and wait_subscribers 0 = start at once.")
    wait_subscribers: int = key(
        0, "... and until at least this many connections are up", lo=0)
    wait_timeout: float = key(30.0, "... but at most this many seconds", lo=0)
    end_delay: float = key(
        2.0, "After the last frame, keep the node up this long (seconds)", lo=0,
        note="So the last frames get through the pipeline before a required=\"true\" camera "
             "ends the launch.")
    width: int = key(0, "V4L2 only: requested capture width (0 = the driver's default)", lo=0)
    height: int = key(0, "V4L2 only: requested capture height (0 = the driver's default)", lo=0)
    base_frame: str = key(
        "", "Publish a static transform base_frame -> frame_id (\"\" = none)",
        note="Use your URDF instead where you have one.")
    mount: List[float] = key(
        [0.0, 0.0, 0.0, -1.5707963, 0.0, -1.5707963],
        "That transform: [x, y, z, roll, pitch, yaw], metres and radians", length=6)


@dataclass(frozen=True)
class SlamNodeParams(Section):
    """slam_node's private params (config/ros.yaml's slam_node); the SLAM's own keys
    (:class:`SlamParams`) are private params of the node too."""

    calibration: str = key(
        "", "Calibration (KITTI calib.txt or camera_info YAML); \"\" = K from camera/camera_info")
    map_frame: str = key("map", "Fixed frame of the map and of slam/path", nonempty=True)
    published_frame: str = key(
        "", "Child frame of the broadcast transform: \"\" = the images' frame (map -> camera)",
        note="Set it to the robot's base frame (with a static base -> camera transform on tf) "
             "to publish map -> base instead, so that map -> base -> camera stays one tree.")
    odom_frame: str = key(
        "", "REP-105: the odometry's frame; set: publish map -> odom (\"\" = no odometry)",
        note="With wheel odometry publishing odom -> base_link, map -> odom is SLAM's camera "
             "pose composed with the inverse of tf's odom -> camera at the image's stamp, so "
             "the tree stays map -> odom -> base_link -> camera. Wins over published_frame.")
    tf_timeout_s: float = key(
        0.05, "How long the odom -> camera lookup waits for tf at the image's stamp (s)", lo=0,
        hi=1)
    save_dir: str = key(
        "", "Folder slam/save writes to; \"\" = the recorder's current run folder",
        note="recorder_node sets the param recorder/run_dir to its run folder "
             "(<out_dir>/<stamp>/); slam/save writes keyframes_tum.txt and map_points.ply "
             "there and has the recorder write survivors.csv and trajectory_tum.txt.")
    lost_error_s: float = key(
        5.0, "/diagnostics: SLAM not tracking this long is an ERROR (shorter: a WARN)", lo=0,
        lo_open=True)
    cloud_every: int = key(
        5, "Publish slam/map_points every N-th frame (the cloud is the biggest message)", lo=1)
    path_length: int = key(
        3000, "Keep at most this many poses in slam/path, the latest (0 = all)", lo=0,
        note="Bounds the message and its cost on a long mission (3000 = 5 min at 10 fps); "
             "0 lets it grow without end. Older poses leave the message: a subscriber that "
             "needs the whole trajectory keeps what it got before.")
    slam_config: str = key(
        "", "YAML file overriding keys of config/slam.yaml (\"\" = the library defaults)")
    detections_wait_s: float = key(
        0.005, "mask_people: seconds an image waits for its detections (then: no person boxes)",
        lo=0, hi=1,
        note="The detector works on the same images; SLAM takes the person boxes of the "
             "DetectionArray with the image's stamp when it is there (or comes within this "
             "wait), else it goes on without them.")


@dataclass(frozen=True)
class DetectorNodeParams(Section):
    """detector_node's private params (config/ros.yaml's detector_node)."""

    buff_size: int = key(
        16777216, "Subscriber's TCP buffer: large, so a whole image fits and stale ones drop",
        lo=1)
    overlay: bool = key(
        True, "Publish detections/image (sector overlay), only while someone subscribes")
    latency_warn_ms: float = key(
        500.0, "/diagnostics: a mean detector time per frame above this is a WARN (ms)", lo=0,
        lo_open=True)


@dataclass(frozen=True)
class ImageDecompressorParams(Section):
    """image_decompressor's private params (config/ros.yaml's image_decompressor)."""

    buff_size: int = key(
        16777216, "Subscriber's TCP buffer: large, so a whole image fits and stale ones drop",
        lo=1)


@dataclass(frozen=True)
class PlannerNodeParams(Section):
    """planner_node's private params (config/ros.yaml's planner_node)."""

    mask: str = key(
        "", "Obstacle mask image (the frame's size); \"\" = none",
        note="Obstacle = a non-zero colour that is opaque (alpha is transparency: alpha below "
             "half scale is free). A mask published on planner/mask (mono8/16, bgr8/16, "
             "rgb8/16, bgra8/16, rgba8/16, ...) replaces it from then on.")
    resize_mask: bool = key(
        False, "Scale a mask of another size to the frame, nearest neighbour",
        note="Else a ~mask file of another size is a fatal error, and a planner/mask image of "
             "another size makes every frame planned as all blocked, with an ERROR (never as "
             "free).")
    grid_frame: str = key(
        "", "Frame of planner/occupancy, cost_field, path and markers: \"\" = the image's",
        note="The grid is a plane `grid_depth` metres in front of the camera, "
             "`grid_resolution` metres per cell.")
    grid_resolution: float = key(0.1, "Metres per grid cell", lo=0, lo_open=True)
    grid_depth: float = key(3.0, "Metres from the camera to the grid's plane", lo=0,
                            lo_open=True)
    buff_size: int = key(16777216, "TCP buffer of the planner/mask subscriber", lo=1)
    input: str = key(
        "rescue", "Detections planned: rescue (detections) or vision (detections/vision)",
        pattern="rescue|vision", pattern_doc="rescue or vision",
        note="vision = vision_msgs/Detection2DArray from any detector (detectnet, "
             "ultralytics_ros, a tracker); the image size comes from camera/camera_info (or "
             "the detections' source_img). min_conf and classes apply to it as to ours.")


@dataclass(frozen=True)
class RecorderNodeParams(Section):
    """recorder_node's private params (config/ros.yaml's recorder_node)."""

    out_dir: str = key(
        "out/ros", "Each run writes into a new out_dir/<YYYYmmdd-HHMMSS>/; out_dir/latest -> it",
        nonempty=True,
        note="The run folder holds annotated.mp4 (annotated.mkv while recording), "
             "recommendations.csv, reference/, survivors.csv, trajectory_tum.txt.")
    fps: float = key(
        0.0, "Video fps; 0 = the camera's (param camera/fps set by camera_node), else 10", lo=0)
    frame_count: int = key(
        0, "Frames the run will have, for the reference frames at 0/25/50/75/100 %", lo=0,
        note="0 = the camera's (param camera/frame_count set by camera_node for files and "
             "folders); when that is unknown too, a reference frame every `reference_every` "
             "frames.")
    reference_every: int = key(100, "See frame_count", lo=1)
    write_video: bool = key(True, "Write annotated.mp4")
    queue_size: int = key(
        100, "Frames waiting to be written (each is one image): beyond, the oldest is dropped",
        lo=1)
    buff_size: int = key(67108864, "TCP buffer of the image subscriber", lo=1)
    save_every_s: float = key(
        5.0, "Rewrite survivors.csv and trajectory_tum.txt this often (s), and at the end", lo=0,
        note="Both in out_dir. Each file is written whole and renamed into place, so a run "
             "killed at any moment keeps a copy at most this old. 0 = at the end only.")
    min_free_mb: float = key(
        500.0, "/diagnostics: free disk below this (MB) in the run's folder is a WARN", lo=0)


@dataclass(frozen=True)
class SurvivorNodeParams(Section):
    """survivor_node's private params (config/ros.yaml's survivor_node)."""

    calibration: str = key(
        "", "Calibration (KITTI calib.txt or camera_info YAML); \"\" = K from camera/camera_info")
    pair_max_gap_s: float = key(
        0.5, "Images SLAM skipped: their detections get a pose interpolated over gaps up to (s)",
        lo=0,
        note="Between the poses just before and just after the image, when those are at most "
             "this far apart; 0 = only the detections of images SLAM tracked (the pose of the "
             "same stamp).")
    pair_timeout_s: float = key(
        5.0, "A detection waits at most this long for its image's pose (s), then is dropped",
        lo=0, lo_open=True,
        note="The poses come with slam/path, every `cloud_every` frames SLAM processes.")
    marker_height: float = key(
        1.7, "Height of a survivor's cylinder in survivors/markers (map units: metres when "
             "metric)", lo=0, lo_open=True)
    marker_radius: float = key(0.25, "Its radius (map units)", lo=0, lo_open=True)
    input: str = key(
        "rescue", "Detections placed: rescue (detections) or vision (detections/vision)",
        pattern="rescue|vision", pattern_doc="rescue or vision",
        note="vision = vision_msgs/Detection2DArray from any detector, filtered by min_conf "
             "and classes (the image size from camera/camera_info or source_img).")


KEYS = Config.keys()
SLAM_KEYS = SlamParams.keys()
NODE_SECTIONS: Dict[str, Type[Section]] = {
    "camera_node": CameraNodeParams,
    "slam_node": SlamNodeParams,
    "detector_node": DetectorNodeParams,
    "planner_node": PlannerNodeParams,
    "recorder_node": RecorderNodeParams,
    "survivor_node": SurvivorNodeParams,
    "image_decompressor": ImageDecompressorParams,
}

# config/<name>: its header comment and its sections (None: the keys at the top level)
DEFAULTS_FILES: Dict[str, Tuple[str, List[Tuple[Optional[str], Type[Section]]]]] = {
    "rescue.yaml": ("""\
rescue_vslam detection-and-planning parameters (the paper's defaults).
Read by the CLI (`./rescue image|video|mission`, `--config` overrides keys) and by the ROS
nodes (as private params). Unknown keys and bad values are rejected at start, naming the key.
""" + _WRITTEN_FROM, [(None, Config)]),
    "slam.yaml": ("""\
Parameters of the monocular ORB SLAM (src/rescue_vslam/slam). Every key is checked; an
unknown key or a bad value is an input error. Generic values for KITTI-like driving and
hand-held indoor sequences: nothing here is tuned to one sequence.
""" + _WRITTEN_FROM, [(None, SlamParams)]),
    "ros.yaml": ("""\
Defaults of the rescue_vslam nodes' private parameters that are not pipeline parameters
(those -- model_path, min_conf, classes, grid sizes, weights, start_px -- come from
config/rescue.yaml and can be set as private params of the same names, or through a YAML
file in the private param `config`; slam_node takes the keys of config/slam.yaml likewise,
or a file in `slam_config`). A launch file or `rosrun ... _key:=value` overrides any of
these; an unknown private param or a bad value stops the node with a ROS fatal error naming
it. Topic names are relative (docs/interfaces.md §5): remap them, or push the nodes into a
namespace per robot.
""" + _WRITTEN_FROM, list(NODE_SECTIONS.items())),
}


def render_defaults_file(name: str) -> str:
    """The text config/<name> must have (``name`` one of DEFAULTS_FILES)."""
    header, sections = DEFAULTS_FILES[name]
    return render_yaml(header, sections)


def main(argv: Optional[List[str]] = None) -> int:
    """Rewrite config/*.yaml from the declarations (``--check``: only say which differ)."""
    check = "--check" in (sys.argv[1:] if argv is None else argv)
    differ = []
    for name in DEFAULTS_FILES:
        path = package_file("config", name)
        text = render_defaults_file(name)
        old = open(path).read() if os.path.isfile(path) else None
        if old != text:
            differ.append(path)
            if not check:
                with open(path, "w") as handle:
                    handle.write(text)
    for path in differ:
        print(("differs: %s" if check else "written: %s") % path)
    return 1 if check and differ else 0


if __name__ == "__main__":
    sys.exit(main())
