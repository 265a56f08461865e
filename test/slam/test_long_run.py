"""A long mission stays bounded: the synthetic straight run played forward then backward,
over and over (as ``bench/soak_bench.py`` loops the KITTI clip and the rescue scenario), keeps
its keyframes, map points and place-recognition database near the size one pass makes, keeps
a pose for every frame, and culled keyframes keep only their pose (one step from a good
keyframe). Structure only: speed lives in ``./rescue bench --only soak``."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.slam.features import Frame
from rescue_vslam.slam.keyframes import KeyframePolicy
from rescue_vslam.slam.map import Map
from rescue_vslam.params.loader import load_params
from slam_helpers import pose_from_rotvec

PASSES = 6


def ping_pong(n_images, n_frames):
    """0, 1, ..., n-1, n-2, ..., 1, 0, 1, ...: the sequence forward, then back, without a jump."""
    period = 2 * (n_images - 1)
    k = np.arange(n_frames) % period
    return np.where(k < n_images, k, period - k)


@pytest.fixture(scope="module")
def looped_run(straight_seq, synthetic_camera):
    """The straight run looped for PASSES passes (about 300 frames), synchronously; the
    system and its status at the end of each pass."""
    from rescue_vslam.slam import SlamSystem
    n_img = len(straight_seq.images)
    period = n_img - 1
    order = ping_pong(n_img, PASSES * period + 1)
    system = SlamSystem(synthetic_camera, load_params(overrides={"threaded": False}))
    at_pass_end = []
    try:
        for n, k in enumerate(order.tolist()):
            system.process(straight_seq.images[k], n / 10.0)
            if n % period == 0 and n > 0:
                mp = system.map
                at_pass_end.append({"status": system.status(), "made": mp.next_kf_id,
                                    "database": len(system.database)})
        system.finish()
    finally:
        system.close()
    return system, order, at_pass_end


def test_every_frame_of_a_long_run_keeps_its_pose(looped_run, straight_seq):
    """A pose for every frame, in order, and on the looped truth (Sim(3) ATE as small as one
    pass's), so nothing was dropped to keep the run bounded."""
    from rescue_vslam.slam.evaluation import ate
    system, order, _ = looped_run
    traj = system.trajectory()
    assert [i for i, _, _ in traj] == list(range(len(order)))
    est = np.array([T[:3, 3] for _, _, T in traj])
    err = ate(est, straight_seq.poses[order, :3, 3])
    assert err.rmse < 0.05, err.rmse   # the run is 3 m long, looped 6 times


def test_revisits_make_few_keyframes_and_the_map_stays_the_size_of_one_pass(looped_run):
    """The first pass maps the place; the others see it again. Keyframes made per later pass
    stay under the first pass's (a revisit near the reference keyframe is no new view),
    and the good keyframes, the map points and the place-recognition database stay near
    the first pass's size instead of growing with every pass."""
    _, _, ends = looped_run
    first = ends[0]
    made = np.diff([e["made"] for e in ends])
    assert len(made) == PASSES - 1
    # (what is still made on a revisit: one keyframe per kf_max_frames, culled again)
    assert max(made[1:]) <= first["made"], (first["made"], made.tolist())
    for e in ends[1:]:
        assert e["status"].keyframes <= 1.5 * first["status"].keyframes + 2, \
            [x["status"].keyframes for x in ends]
        assert e["status"].map_points <= 2.0 * first["status"].map_points, \
            [x["status"].map_points for x in ends]
        assert e["database"] == e["status"].keyframes  # culled keyframes leave it
    # the last passes are no bigger than the middle ones: bounded, not slowly growing
    mid, last = ends[PASSES // 2], ends[-1]
    assert last["status"].keyframes <= mid["status"].keyframes + 3
    assert last["status"].map_points <= 1.25 * mid["status"].map_points


def test_culled_keyframes_keep_only_their_pose_one_step_from_a_good_one(looped_run):
    system, _, _ = looped_run
    mp = system.map
    culled = [k for k in mp.keyframes.values() if k.bad]
    assert len(culled) >= 5  # the loop culls: otherwise this test checks nothing
    for kf in culled:
        assert len(kf.desc) == len(kf.uv) == len(kf.point_ids) == 0 and not kf.bow
        assert not mp.keyframes[kf.parent].bad
        assert kf.id in mp.culled_children[kf.parent]
    good = {k.id for k in mp.keyframes.values() if not k.bad}
    held = set().union(*mp.culled_children.values()) if mp.culled_children else set()
    assert held == {k.id for k in culled} and set(mp.culled_children) <= good


def _keyframe(mp, index, T_cw):
    f = Frame(index, index / 10.0, np.zeros((4, 2)), np.zeros(4, dtype=np.int64),
              np.zeros((4, 32), dtype=np.uint8), 1.2, (640, 480))
    return mp.add_keyframe(f, T_cw)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(3, 9), seed=st.integers(0, 10 ** 6), data=st.data())
def test_culling_in_any_order_resolves_every_pose_as_the_chain_would(n, seed, data):
    """Keyframes culled in any order onto any good keyframe, the good ones then moved (as a
    BA moves them): each culled keyframe resolves to its pose relative to the keyframe it was
    culled onto, composed down the chain of later culls (what the pose was before the
    chain was shortened), and is one step from a good keyframe."""
    rng = np.random.default_rng(seed)
    mp = Map()
    for i in range(n):
        _keyframe(mp, i, pose_from_rotvec(rng.normal(0, 0.3, 3), rng.normal(0, 1, 3)))
    parent_at_cull = {}
    rel_at_cull = {}
    for _ in range(data.draw(st.integers(1, n - 1))):
        good = [k for k in mp.keyframes.values() if not k.bad]
        kf = data.draw(st.sampled_from(good))
        parent = data.draw(st.sampled_from([k for k in good if k.id != kf.id]))
        parent_at_cull[kf.id] = parent.id
        rel_at_cull[kf.id] = kf.T_cw @ np.linalg.inv(parent.T_cw)
        mp.set_bad(kf, parent)
    for k in mp.keyframes.values():
        if not k.bad:
            k.T_cw = pose_from_rotvec(rng.normal(0, 0.3, 3), rng.normal(0, 1, 3)) @ k.T_cw

    def by_chain(kid):
        kf = mp.keyframes[kid]
        if not kf.bad:
            return kf.T_cw
        return rel_at_cull[kid] @ by_chain(parent_at_cull[kid])

    for kid in parent_at_cull:
        assert np.allclose(mp.resolved_pose(kid), by_chain(kid), atol=1e-9)
        assert not mp.keyframes[mp.keyframes[kid].parent].bad


def test_a_frame_near_the_reference_keyframe_is_no_new_view():
    """Far from the last keyframe but near the reference keyframe (a place seen before):
    no translation or rotation keyframe; the same frame without that reference gets one."""
    params = load_params()
    mp = Map()
    thr = params.kf_max_translation   # median depth 1 (a fresh policy)
    old = _keyframe(mp, 0, pose_from_rotvec([0, 0, 0], [0, 0, 0]))
    last = _keyframe(mp, 1, pose_from_rotvec([0, np.radians(30), 0], [-5 * thr, 0, 0]))
    f = Frame(4, 0.4, np.zeros((0, 2)), np.zeros(0, dtype=np.int64),
              np.zeros((0, 32), dtype=np.uint8), 1.2, (640, 480))
    f.T_cw = pose_from_rotvec([0, 0, 0], [-0.2 * thr, 0, 0])
    policy = KeyframePolicy(params)
    alone = policy.reasons(f, last, None, mp, 500, mapper_idle=True)
    assert "translation" in alone and "rotation" in alone
    assert policy.reasons(f, last, old, mp, 500, mapper_idle=True) == []
    old.bad = True   # a culled reference says nothing about the place
    assert "translation" in policy.reasons(f, last, old, mp, 500, mapper_idle=True)
