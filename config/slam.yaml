# Parameters of the monocular ORB SLAM (src/rescue_vslam/slam). Every key is checked; an
# unknown key or a bad value is an input error. Generic values for KITTI-like driving and
# hand-held indoor sequences: nothing here is tuned to one sequence.

# --- features (ORB over a scale pyramid, spread over the image by a grid) ---
orb_features: 2000          # keypoints kept per frame
orb_scale_factor: 1.2       # pyramid scale step
orb_levels: 8               # pyramid levels
orb_fast_threshold: 12      # FAST threshold (low: the grid then keeps the best per cell)
grid_cell_px: 32            # cell size of the keypoint distribution grid
orb_patch_size: 31          # descriptor patch (OpenCV: 31 takes ORB's learned test pattern, any
                            # other size a random one). The vocabulary must be trained on the same:
                            # vocabularies for 31 and 23 are shipped. 23 with edge 14 is more
                            # accurate on KITTI copies but makes more map points: 12 against 19
                            # fps on the clip (README, SLAM)
orb_edge_threshold: 19      # no keypoint nearer a pyramid level's edge than this (px at that level)

# --- initialisation (two views, homography vs essential matrix) ---
init_min_matches: 100       # matches needed to try
init_min_points: 60         # triangulated points needed to accept
init_min_parallax_deg: 1.0  # median parallax of the triangulated points
init_homography_ratio: 0.45 # R_H = S_H / (S_H + S_F) above this picks the homography
init_min_consistent: 0.5    # share of the model's inliers the chosen motion must explain
init_agreement_translation_deg: 30.0 # the fundamental matrix's and the 5-point essential matrix's
init_agreement_rotation_deg: 3.0     # motions must agree this well, else the start waits a frame
init_max_reference_age: 20  # frames before the reference frame is replaced
metric_depth_prior: null    # metres of median scene depth (null: map scaled to median depth 1)

# --- matching and tracking ---
match_max_hamming: 80       # descriptor distance accepted when searching by projection
match_ratio: 0.8            # best/second-best ratio (initialisation, relocalisation, loops)
search_radius_motion: 15.0  # px, search window around points predicted by the motion model
search_radius_local: 4.0    # px, search window for the local map after the first pose fix
pose_from_seasoned_points: true # final pose fit to points seen by >= 3 keyframes (if >= min_tracked_points)
min_tracked_points: 30      # fewer inliers than this: the frame is lost
reloc_min_inliers: 30       # PnP RANSAC inliers to accept a relocalisation
reset_when_lost_keyframes: 5 # lost with this many keyframes or fewer and not relocalised: the
                            # young map is dropped and SLAM starts again from this frame
                            # (ORB-SLAM's reset); 0 = never

# --- keyframes ---
kf_max_translation: 0.08    # translation since last keyframe, in units of median scene depth
kf_max_rotation_deg: 5.0    # rotation since last keyframe
kf_min_tracked_ratio: 0.8   # tracked points / points of the reference keyframe
kf_max_frames: 10           # at most this many frames between keyframes
kf_min_frames: 2            # at least this many frames between keyframes, unless the track is
                            # weak (< 2 x min_tracked_points): the last keyframe's local BA is
                            # still running on the next frame (ORB-SLAM: none while mapping is busy)
kf_min_frames_from: 5       # ... once this many keyframes have been made (a young map takes every one)

# --- local mapping and bundle adjustment ---
covisible_keyframes: 8      # keyframes whose points form the local map
triangulation_neighbours: 3 # covisible keyframes to triangulate new points with
min_triangulation_parallax_deg: 0.8
triangulation_max_hamming: 50 # descriptor distance for a new point's match (ORB-SLAM's TH_LOW)
triangulation_ratio: 0.6    # best/second best among the candidates on the epipolar line
ba_window: 7                # keyframes optimised by local BA (the new one and its best covisible)
ba_fixed: 3                 # other keyframes seeing the window's points, held fixed
ba_iterations: 10           # Levenberg-Marquardt iterations (GTSAM)
ba_first_pass_iterations: 5 # of those, with every observation; the rest without the ones then
                            # beyond chi2(2, 0.95), as ORB-SLAM's local BA (0: one round). Also in
                            # the BA at initialisation and at the end (there: 5 of 20)
ba_min_relative_decrease: 0.001 # a round ends once an iteration lowers the cost by less than
                            # this share of it (GTSAM's relative error tolerance; 0: only once
                            # the cost stops falling)
ba_huber_px: 2.45           # Huber threshold on reprojection error (sqrt(chi2(2, 0.95)))
redundant_kf_ratio: 0.9     # a keyframe whose points are seen this often elsewhere is culled

# --- loop closure (bag of words + Sim(3) + pose graph) ---
loop_closure: true
vocabulary: null            # .npz of binary words; null: the vocabulary shipped in the package
loop_min_keyframe_gap: 10   # candidates must be at least this many keyframes older
loop_min_score: 0.02        # BoW similarity a candidate needs (L1 score, 0..1)
loop_consistency: 2         # consecutive keyframes that must agree on a loop
loop_min_inliers: 30        # Sim(3) RANSAC inliers to accept a loop

# --- end of a run ---
final_global_ba: true       # bundle adjustment of all keyframes and points once the run ends
final_frame_refinement: true # then every other tracked frame's pose re-fitted to the final map

# --- execution ---
# threaded: features of the next image extracted in a second thread while this one is tracked,
# and bundle adjustment in a worker process (GTSAM holds the GIL), fed by a background thread;
# false: everything in the caller's thread, one step after the other (deterministic, tests).
threaded: true
# local mapping (triangulation, fusion, culling) and loop detection in a thread of their own
# too. Off by default: under the GIL that thread bought no frame rate on 2 cores but left
# tracking on a map one keyframe behind (see README, SLAM benchmark).
local_mapping_thread: false
# threaded: a keyframe's local BA runs while this many further frames are tracked, then its
# result goes into the map (waiting for it if need be) before the next frame: results land at
# fixed points, so runs do not depend on thread timing. 0 = before the very next frame.
ba_apply_delay_frames: 1
