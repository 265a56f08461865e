# Parameters of the monocular ORB SLAM (src/rescue_vslam/slam). Every key is checked; an
# unknown key or a bad value is an input error. Generic values for KITTI-like driving and
# hand-held indoor sequences: nothing here is tuned to one sequence.
# Written from the declarations in src/rescue_vslam/params/schema.py (type, range, default and
# meaning of every key): change a key there, then `./rescue env python -m
# rescue_vslam.params.schema` rewrites this file (a test checks that the two agree).

# --- features (ORB over a scale pyramid, spread over the image by a grid) ---
# keypoints kept per frame
orb_features: 2000          # an integer >= 100
# pyramid scale step
orb_scale_factor: 1.2       # a number in (1, 2]
# pyramid levels
orb_levels: 8               # an integer >= 1
# FAST threshold (low: the grid then keeps the best per cell)
orb_fast_threshold: 12      # an integer >= 1
# cell size of the keypoint distribution grid
grid_cell_px: 32            # an integer >= 8
# descriptor patch. OpenCV: 31 takes ORB's learned test pattern, any other size a random one.
# The vocabulary must be trained on the same: vocabularies for 31 and 23 are shipped. 23 with
# edge 14 is more accurate on KITTI copies but makes more map points: 12 against 19 fps on the
# clip (README, SLAM).
orb_patch_size: 31          # an integer >= 5
# no keypoint nearer a pyramid level's edge than this (px at that level)
orb_edge_threshold: 19      # an integer >= 3

# --- initialisation (two views, homography vs essential matrix) ---
# matches needed to try
init_min_matches: 100       # an integer >= 8
# triangulated points needed to accept
init_min_points: 60         # an integer >= 8
# median parallax of the triangulated points
init_min_parallax_deg: 1.0  # a number in [0, 90]
# R_H = S_H / (S_H + S_F) above this picks the homography
init_homography_ratio: 0.45 # a number in [0, 1]
# share of the model's inliers the chosen motion must explain
init_min_consistent: 0.5    # a number in [0, 1]
# translation agreement of the fundamental and 5-point essential matrices. The fundamental
# matrix's and the 5-point essential matrix's motions must agree this well (translation and
# rotation), else the start waits a frame.
init_agreement_translation_deg: 30.0 # a number in [0, 180]
# rotation agreement of the fundamental and 5-point essential matrices
init_agreement_rotation_deg: 3.0 # a number in [0, 180]
# on a disagreement, take the 5-point motion if it held since the frame before. Where the
# fundamental matrix's and the 5-point motions disagree: against the same reference, this
# frame's and the previous frame's 5-point motions agree (init_agreement_*) and their
# fundamental-matrix motions do not: the estimate that holds from frame to frame is the one the
# matches support, the one that jumps is RANSAC's noise. On a forward walk the fundamental
# matrix is often the wrong one (translation 60-120 deg off) and the start waited 30+ frames.
# false: a disagreement always waits.
init_consecutive_five_point: true # true or false
# frames before the reference frame is replaced
init_max_reference_age: 20  # an integer >= 1
# metres of median scene depth (null: map scaled to median depth 1)
metric_depth_prior: null    # null or a number > 0
# camera height above the floor in metres: makes the map metric (null: off). The ground plane is
# fitted to the map points below the cameras and the scale set so the camera stands this high
# above it (KITTI: 1.65). docs/interfaces.md §6.
camera_height_m: null       # null or a number > 0
# keypoints inside person boxes are not used (where boxes are given). People move: their
# keypoints would pull the pose and enter the map. The mission runs the detector first on each
# frame and gives SLAM its boxes.
mask_people: true           # true or false

# --- matching and tracking ---
# descriptor distance accepted when searching by projection
match_max_hamming: 80       # an integer >= 1
# best/second-best ratio (initialisation, relocalisation, loops)
match_ratio: 0.8            # a number in (0, 1]
# px, search window around points predicted by the motion model
search_radius_motion: 15.0  # a number in (0, 1000]
# px, search window for the local map after the first pose fix
search_radius_local: 4.0    # a number in (0, 1000]
# final pose fit to points seen by >= 3 keyframes (if >= min_tracked_points)
pose_from_seasoned_points: true # true or false
# fewer inliers than this: the frame is lost
min_tracked_points: 30      # an integer >= 6
# PnP RANSAC inliers to accept a relocalisation
reloc_min_inliers: 30       # an integer >= 6
# a turn on the spot tracked with a step nothing else shows keeps the last centre. Checked on
# frames turned by at least 1 degree since the previous one. When the tracked translation moves
# the tracked points' pixels by 6 px or more (twice the rotation test's 3 px), the motion model
# predicted a step that moves them by less than 3 px (the camera standing or turning on the
# spot; none after a relocalisation), and a rotation about the camera centre alone explains the
# two frames' matches (the infinite homography), the step is in neither the views nor the motion
# (it comes of tracking a turn on few points) and would become a false baseline for the
# keyframes made in the turn: the frame takes the previous centre and the views' rotation. A
# step the motion model predicts (walking on through a turn) stands even where a rotation mimics
# it (bas-relief: a sideways step before a flat wall); a far scene is left alone.
hold_centre_in_turns: true  # true or false
# lost with this many keyframes or fewer and not relocalised: reset. The young map is dropped
# and SLAM starts again from this frame (ORB-SLAM's reset); 0 = never.
reset_when_lost_keyframes: 5 # an integer >= 0
# lost, not relocalised, not reset: a new map chained on (null: with camera height). Lost frames
# are held on (turned by the rotation alone when that explains them, else moved on at the last
# velocity) until a new two-view start; the new map starts at that pose. Its scale: with
# camera_height_m, measured from the floor near the join; without, that of the same cruising
# speed, a guess. null (the default) turns it on only where the scale is measured: on rescue
# scenario seeds 0, 7, 11 and 21 the offline mission then finds 11 of 16 standing people once,
# against 3 when a turn on the spot loses the map for the rest of the run; on the evaluation set
# (no camera height) the guessed scale raises the ATE 0.3 -> 2 % of path. A floor must lie at
# least its candidates' margin under the cameras: a tilted layer just under them once chained a
# live map 450x too large (experiments.md, 2026-12-22).
new_map_when_lost: null     # null or true or false

# --- keyframes ---
# translation since last keyframe, in units of median scene depth
kf_max_translation: 0.08    # a number > 0
# rotation since last keyframe
kf_max_rotation_deg: 5.0    # a number in (0, 180]
# tracked points / points of the reference keyframe
kf_min_tracked_ratio: 0.8   # a number in [0, 1]
# at most this many frames between keyframes
kf_max_frames: 10           # an integer >= 1
# at least this many frames between keyframes, unless the track is weak. Weak: < 2 x
# min_tracked_points. The last keyframe's local BA is still running on the next frame (ORB-SLAM:
# none while mapping is busy).
kf_min_frames: 2            # an integer >= 1
# ... once this many keyframes have been made (a young map takes every one)
kf_min_frames_from: 5       # an integer >= 0

# --- local mapping and bundle adjustment ---
# keyframes whose points form the local map
covisible_keyframes: 8      # an integer >= 1
# covisible keyframes to triangulate new points with
triangulation_neighbours: 3 # an integer >= 1
# parallax a new point needs
min_triangulation_parallax_deg: 0.8 # a number in [0, 90]
# descriptor distance for a new point's match (ORB-SLAM's TH_LOW)
triangulation_max_hamming: 50 # an integer >= 1
# best/second best among the candidates on the epipolar line
triangulation_ratio: 0.6    # a number in (0, 1]
# keyframes optimised by local BA (the new one and its best covisible)
ba_window: 7                # an integer >= 2
# other keyframes seeing the window's points, held fixed
ba_fixed: 3                 # an integer >= 1
# what solves local and global BA. schur: Levenberg-Marquardt on the reduced camera system in
# numpy (the points' 3x3 blocks solved out, then the free poses); gtsam: GTSAM's Levenberg-
# Marquardt on the factor graph. The same cost, schedule and stopping rule, so the same optimum
# (poses agree to 1e-6); schur takes 2-3x less time.
ba_solver: schur            # a string of schur or gtsam
# Levenberg-Marquardt iterations
ba_iterations: 10           # an integer >= 1
# of those, the ones with every observation. The rest run without the observations then beyond
# chi2(2, 0.95), as ORB-SLAM's local BA (0: one round). Also in the BA at initialisation and at
# the end (there: 5 of 20).
ba_first_pass_iterations: 5 # an integer >= 0
# a round ends once an iteration lowers the cost by less than this share. GTSAM's relative error
# tolerance (either solver); 0: only once the cost stops falling.
ba_min_relative_decrease: 0.001 # a number in [0, 1]
# Huber threshold on reprojection error (sqrt(chi2(2, 0.95)))
ba_huber_px: 2.45           # a number in (0, 1000]
# a keyframe whose points are seen this often elsewhere is culled
redundant_kf_ratio: 0.9     # a number in (0, 1]

# --- loop closure (bag of words + Sim(3) + pose graph) ---
# detect and close loops
loop_closure: true          # true or false
# .npz of binary words; null: the vocabulary shipped in the package
vocabulary: null            # null or a path
# candidates must be at least this many keyframes older
loop_min_keyframe_gap: 10   # an integer >= 1
# BoW similarity a candidate needs (L1 score, 0..1)
loop_min_score: 0.02        # a number in [0, 1]
# consecutive keyframes that must agree on a loop
loop_consistency: 2         # an integer >= 1
# Sim(3) RANSAC inliers to accept a loop
loop_min_inliers: 30        # an integer >= 6
# a loop's Sim(3) turning the keyframe less than this (and the next two) is linked. A loop whose
# Sim(3) turns the current keyframe less than this, shifts it less than
# loop_consistent_translation and rescales less than loop_consistent_scale agrees with the map:
# it is linked (the loop side's points fused into the current keyframe's neighbourhood, nothing
# moved; local and final BA absorb the rest), not corrected. A correction bends the whole map
# through the pose graph, so it is kept for what a keyframe step (kf_max_rotation_deg,
# kf_max_translation) does not already leave to the local BA.
loop_consistent_rotation_deg: 2.0 # a number >= 0
# ... and shifting its centre less than this share of its median scene depth
loop_consistent_translation: 0.05 # a number >= 0
# ... and rescaling by less than this (|log s|)
loop_consistent_scale: 0.05 # a number >= 0
# a loop is linked too when the map as it is explains this share of its inliers. Reprojection in
# both keyframes with no correction against the Sim(3)'s: then the matches cannot tell a
# correction from none (a Sim(3) fitted to the poor depths of a wall seen from afar), and
# nothing is moved.
loop_consistent_inlier_ratio: 0.5 # a number in (0, 1]
# covisible neighbours that must see the loop where a correction puts them. Each must match
# loop_min_inliers of the loop side's points at its pose moved by the Sim(3). A correction is
# then kept only if the whole map's robust reprojection cost (every observation, the fused ones
# included) is lower after it than before; else it is rolled back and the map restored exactly.
loop_confirmations: 2       # an integer >= 0

# --- end of a run ---
# bundle adjustment of all keyframes and points once the run ends
final_global_ba: true       # true or false
# then every other tracked frame's pose re-fitted to the final map
final_frame_refinement: true # true or false

# --- execution ---
# feature extraction and bundle adjustment beside tracking. Features of the next image extracted
# in a second thread while this one is tracked, and bundle adjustment in a worker process (GTSAM
# holds the GIL), fed by a background thread; false: everything in the caller's thread, one step
# after the other (deterministic, tests).
threaded: true              # true or false
# local mapping and loop detection in a thread of their own too. Local mapping: triangulation,
# fusion, culling. Off by default: under the GIL that thread bought no frame rate on 2 cores but
# left tracking on a map one keyframe behind (see README, SLAM benchmark).
local_mapping_thread: false # true or false
# threaded: frames tracked while a keyframe's local BA runs. Then its result goes into the map
# (waiting for it if need be) before the next frame: results land at fixed points, so runs do
# not depend on thread timing. 0 = before the very next frame.
ba_apply_delay_frames: 1    # an integer >= 0
