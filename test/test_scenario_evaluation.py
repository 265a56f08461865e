"""scenario.evaluation: survivors scored against a scenario's ground truth."""

import numpy as np

from rescue_vslam.scenario import PersonRow
from rescue_vslam.scenario.evaluation import score_survivors
from rescue_vslam.survivors.tracker import Survivor


def people_rows(frames=20):
    rows = []
    for f in range(frames):
        rows.append(PersonRow(f, 0, 1.0, 0.6, 5.0, (0, 0, 1, 1), 1.0, 0))        # stands
        rows.append(PersonRow(f, 1, -2.0, 0.6, 8.0, (0, 0, 1, 1), 1.0, 0))       # stands
        rows.append(PersonRow(f, 2, 0.1 * f, 0.6, 3.0, (0, 0, 1, 1), 1.0, 1))    # walks
        rows.append(PersonRow(f, 3, 9.0, 0.6, 9.0, None, 0.0, 0))                # never shown
    return rows


def surv(i, x, z, last=19, moving=False):
    return Survivor(i, np.array([x, 0.6, z]), 0, last, 10, 0.9, moving)


def test_each_standing_person_found_once_with_its_floor_error():
    s = score_survivors([surv(1, 1.3, 5.4), surv(2, -2.0, 8.1), surv(3, 1.9, 3.0, moving=True)],
                        people_rows())
    assert (s.seen_standing, s.seen_walking) == (2, 1)            # person 3 never shown
    assert s.standing_found_once == 2 and s.standing_missed == 0 and s.unmatched == 0
    assert abs(s.errors[0] - 0.5) < 1e-12 and abs(s.errors[1] - 0.1) < 1e-12
    assert s.floor_error_max == s.errors[0]
    assert s.walkers_found == 1 and s.walkers_marked_moving == 1  # compared at its last frame


def test_duplicates_misses_and_strays_are_counted():
    s = score_survivors([surv(1, 1.0, 5.0), surv(2, 1.2, 5.2), surv(3, 20.0, 20.0),
                         surv(4, 0.0, 3.0, last=0)], people_rows())
    assert s.standing_found_twice == 1 and s.standing_found_once == 0
    assert s.standing_missed == 1 and s.unmatched == 1
    assert s.walkers_found == 1 and s.walkers_marked_moving == 0
    # a survivor in map units (scale 10x off) matches nobody: the score fits no alignment
    far = score_survivors([surv(1, 0.1, 0.5)], people_rows())
    assert far.standing_found_once == 0 and far.unmatched == 1


def test_survivors_are_brought_onto_the_truth_by_the_trajectory_alone():
    # SLAM started 40 frames in: its frame is the truth's turned 90 degrees and shifted; the
    # rigid fit of the camera path undoes that, and a scale error is left in (no scale fitted)
    from rescue_vslam.scenario.evaluation import rigid_alignment
    rng = np.random.default_rng(1)
    true = np.tile(np.eye(4), (60, 1, 1))
    true[:, :3, 3] = np.cumsum(rng.normal(0, 0.2, (60, 3)) * [1, 0, 1], axis=0)
    c, s = 0.0, 1.0
    A = np.array([[c, 0, s, 2.0], [0, 1, 0, 0.0], [-s, 0, c, -3.0], [0, 0, 0, 1]])  # truth -> slam
    traj = [(i, i / 10.0, A @ true[i]) for i in range(40, 60)]
    R, t = rigid_alignment(traj, true)
    person = np.array([1.0, 0.6, 5.0])
    in_slam = A[:3, :3] @ person + A[:3, 3]
    assert np.allclose(R @ in_slam + t, person, atol=1e-9)
    rows = [PersonRow(f, 0, 1.0, 0.6, 5.0, (0, 0, 1, 1), 1.0, 0) for f in range(10)]
    found = score_survivors([Survivor(1, in_slam, 0, 9, 10, 0.9, False)], rows,
                            alignment=(R, t))
    assert found.standing_found_once == 1 and found.floor_error_max < 1e-9
    assert score_survivors([Survivor(1, in_slam, 0, 9, 10, 0.9, False)], rows).unmatched == 1
