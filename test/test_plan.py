"""plan_frame and its per-person records (no detector: detections made by hand)."""

import math
import subprocess
import sys

import numpy as np
import pytest

from lib_helpers import ROOT, cli_env
from rescue_vslam.detection.detector import make_detection
from rescue_vslam.io.outputs import csv_rows
from rescue_vslam.planning.astar import astar, cost_field, path_cost
from rescue_vslam.planning.plan import FramePlan, PersonPlan, plan_frame, start_pixel
from rescue_vslam.planning.recommendation import rank_by_score, recommendation_scores
from rescue_vslam.planning.sectors import grid_cell, sector_label

W, H = 768, 576


def person(cx, cy, conf):
    return make_detection(0, "person", conf, cx - 20, cy - 50, cx + 20, cy + 50)


@pytest.fixture
def people():
    # left middle, centre, top right (behind the wall below), bottom right
    return [person(100, 300, 0.6), person(380, 280, 0.9), person(700, 60, 0.8),
            person(650, 520, 0.4)]


@pytest.fixture
def wall():
    occ = np.zeros((30, 30), np.uint8)
    occ[8, 15:] = 1          # closes off the top-right corner ...
    occ[:9, 15] = 1          # ... completely
    return occ


def test_one_record_per_person_in_detection_order(config, people, wall):
    plan = plan_frame(people, W, H, config, occupancy=wall)
    assert isinstance(plan, FramePlan) and (plan.width, plan.height) == (W, H)
    assert [p.index for p in plan.persons] == [0, 1, 2, 3]
    assert [p.detection for p in plan.persons] == people
    start = start_pixel(W, H, None)
    assert plan.start_px == start == (W / 2.0, H - 1.0)
    assert plan.start_cell == grid_cell(start[0], start[1], W, H, 30, 30)
    lengths, distances = [], []
    for p, det in zip(plan.persons, people):
        assert isinstance(p, PersonPlan)
        assert p.sector == sector_label(det.cx, det.cy, W, H)
        assert p.cell == grid_cell(det.cx, det.cy, W, H, 30, 30)
        assert p.path == astar(wall, plan.start_cell, p.cell)
        assert p.reachable == (p.path is not None)
        assert p.path_length == (None if p.path is None else path_cost(p.path))
        assert p.pixel_distance == math.hypot(det.cx - start[0], det.cy - start[1])
        lengths.append(p.path_length)
        distances.append(p.pixel_distance)
    assert not plan.persons[2].reachable and plan.persons[2].path_length is None
    assert all(plan.persons[i].reachable for i in (0, 1, 3))
    confidences = [d.confidence for d in people]
    scores = recommendation_scores(confidences, lengths, distances,
                                   config.w_conf, config.w_path, config.w_dist)
    assert [p.score for p in plan.persons] == scores
    ranking = rank_by_score(scores, confidences)
    assert [p.index for p in plan.ranked] == ranking
    assert [p.rank for p in plan.ranked] == [1, 2, 3, 4]
    assert plan.target is plan.ranked[0] and plan.target.rank == 1
    assert plan.target_path == plan.target.path


def test_records_are_frozen(config, people):
    plan = plan_frame(people, W, H, config)
    with pytest.raises(AttributeError):
        plan.persons[0].rank = 7


def test_no_detections(config):
    plan = plan_frame([], W, H, config)
    assert plan.persons == () and plan.ranked == []
    assert plan.target is None and plan.target_path is None
    assert csv_rows(0, plan) == []


def test_cost_field_on_demand(config, people, wall):
    plan = plan_frame(people, W, H, config, occupancy=wall)
    assert plan.cost_field is None
    field = plan.ensure_cost_field()
    assert plan.ensure_cost_field() is field
    assert np.array_equal(field, cost_field(wall, plan.start_cell))
    for p in plan.persons:
        if p.reachable and not wall[p.cell]:
            assert p.path_length == pytest.approx(field[p.cell])
    assert plan_frame(people, W, H, config, with_cost_field=True).cost_field is not None


def test_configured_start_pixel(config, people):
    plan = plan_frame(people, W, H, config.replace(start_px=[10, 20]))
    assert plan.start_px == (10.0, 20.0)
    assert plan.start_cell == grid_cell(10, 20, W, H, 30, 30)
    assert plan.persons[0].pixel_distance == math.hypot(100 - 10, 300 - 20)


def test_csv_rows_top_five_by_rank(config, wall):
    crowd = [person(60 + 60 * i, 100 + 35 * i, 0.3 + 0.05 * i) for i in range(8)]
    plan = plan_frame(crowd, W, H, config, occupancy=wall)
    rows = csv_rows(12, plan)
    assert [r[1] for r in rows] == ["1", "2", "3", "4", "5"]
    for row, p in zip(rows, plan.ranked):
        det = p.detection
        assert row == ["12", str(p.rank), p.sector, "%.1f" % det.cx, "%.1f" % det.cy,
                       "%.4f" % det.confidence, "%.4f" % p.score,
                       "" if p.path_length is None else "%.3f" % p.path_length,
                       "%.1f" % p.pixel_distance, str(p.cell[0]), str(p.cell[1])]


def test_planning_does_not_import_the_detector():
    code = ("import sys; import rescue_vslam.planning.plan; "
            "print(sorted(m for m in sys.modules if m.startswith('rescue_vslam.detection')))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=cli_env(),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_sector_overlay_of_a_plan_and_of_bare_detections(config, people):
    """The detector node draws sectors without a plan: same picture, no target colour."""
    from rescue_vslam.viz.overlays import draw_sector_overlay, draw_sectors
    frame = np.random.default_rng(3).integers(0, 255, (H, W, 3), dtype=np.uint8)
    plan = plan_frame(people, W, H, config)
    labelled = [(p.detection, p.sector, p.rank == 1) for p in plan.persons]
    assert np.array_equal(draw_sector_overlay(frame, plan), draw_sectors(frame, labelled))
    plain = draw_sectors(frame, [(d, s, False) for d, s, _ in labelled])
    assert not np.array_equal(plain, draw_sectors(frame, labelled))
