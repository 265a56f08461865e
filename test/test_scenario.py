"""The rescue scenario generator (DESIGN §6): determinism, exact ground truth (floor, walls,
people), the files' formats, atomic writing, the CLI, and YOLO finding the standing people.

Small frame counts where files are written; the scene's own renders (with the per-pixel
depth and surface buffers) where geometry is checked."""

import glob
import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest
import yaml

from lib_helpers import cli_env
from rescue_vslam.errors import InputError
from rescue_vslam.scenario import (CEILING, FLOOR, PEOPLE_HEADER, PERSON, WALL, build_scene,
                                   generate, load)
from rescue_vslam.scenario import generator as scenario_generator
from rescue_vslam.slam.camera import load_calibration

SEED = 3
FRAMES = 12


@pytest.fixture(scope="module")
def built(vtest_path):
    """Seed SEED's whole (natural-length) scene, not written."""
    return build_scene(SEED, video=vtest_path)


@pytest.fixture(scope="module")
def written(tmp_path_factory, vtest_path):
    """Seed SEED's first FRAMES frames, written by a build of its own."""
    out = str(tmp_path_factory.mktemp("scenario") / "s")
    info = generate(out, seed=SEED, frames=FRAMES, video=vtest_path)
    return out, info


@pytest.fixture(scope="module")
def sampled(built):
    """The people's ground truth of every 3rd frame of the natural route: {frame: views}."""
    return {k: built.scene.render(k)[1] for k in range(0, built.scene.frames, 3)}


def _memo_build(monkeypatch, cache={}):
    """build_scene, memoised (the atomic-write and CLI tests need files, not new scenes)."""
    real = scenario_generator.build_scene

    def memo(seed=0, frames=None, video=None):
        key = (seed, frames, video)
        if key not in cache:
            cache[key] = real(seed, frames, video)
        return cache[key]
    monkeypatch.setattr(scenario_generator, "build_scene", memo)


def _world_to_camera(T_wc: np.ndarray, p: np.ndarray) -> np.ndarray:
    R, t = T_wc[:3, :3], T_wc[:3, 3]
    return (np.asarray(p, float) - t) @ R


def _project(K: np.ndarray, pc: np.ndarray) -> np.ndarray:
    return np.stack([K[0, 0] * pc[..., 0] / pc[..., 2] + K[0, 2],
                     K[1, 1] * pc[..., 1] / pc[..., 2] + K[1, 2]], axis=-1)


def _back_project(K: np.ndarray, T_wc: np.ndarray, u, v, depth) -> np.ndarray:
    pc = np.stack([(u - K[0, 2]) / K[0, 0] * depth, (v - K[1, 2]) / K[1, 1] * depth, depth], axis=-1)
    return pc @ T_wc[:3, :3].T + T_wc[:3, 3]


def _crosses_walls(a: np.ndarray, b: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """For floor segments a[i] -> b[i] (x, z), True where one crosses any wall segment."""
    p, r = a[:, None, :], (b - a)[:, None, :]
    q, s = walls[None, :, 0, :], (walls[:, 1, :] - walls[:, 0, :])[None, :, :]

    def cross(m, n):
        return m[..., 0] * n[..., 1] - m[..., 1] * n[..., 0]
    den = cross(r, s)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross(q - p, s) / den
        w = cross(q - p, r) / den
    hit = (np.abs(den) > 1e-12) & (t >= -1e-9) & (t <= 1 + 1e-9) & (w >= -1e-9) & (w <= 1 + 1e-9)
    return hit.any(axis=1)


# --- files and formats -----------------------------------------------------------------

def test_files_and_their_formats(written):
    out, info = written
    names = sorted(os.listdir(out))
    assert names == ["calib.txt", "camera_info.yaml", "images", "people.csv", "poses.txt",
                     "scenario.json"]
    images = sorted(os.listdir(os.path.join(out, "images")))
    assert images == ["%06d.png" % k for k in range(FRAMES)]
    img = cv2.imread(os.path.join(out, "images", images[0]), cv2.IMREAD_UNCHANGED)
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    with open(os.path.join(out, "people.csv")) as handle:
        lines = handle.read().splitlines()
    assert lines[0] == "frame,person_id,x,y,z,x1,y1,x2,y2,visible,moving"
    assert lines[0].split(",") == PEOPLE_HEADER
    assert len(lines) == 1 + FRAMES * len(info.people)
    with open(os.path.join(out, "poses.txt")) as handle:
        poses = [ln.split() for ln in handle.read().splitlines()]
    assert len(poses) == FRAMES and all(len(p) == 12 for p in poses)
    with open(os.path.join(out, "scenario.json")) as handle:
        data = json.load(handle)
    for key in ("seed", "camera_height_m", "fps", "width", "height", "frames", "path_length_m",
                "floor_plan", "people"):
        assert key in data
    assert data["seed"] == SEED and data["frames"] == FRAMES and data["fps"] == 10.0
    assert (data["width"], data["height"]) == (640, 480)
    assert len(data["floor_plan"]["walls"]) >= 12
    kinds = [p["kind"] for p in data["people"]]
    assert kinds.count("standing") >= 2 and 1 <= kinds.count("walking") <= 2
    for p in data["people"]:
        assert 1.5 <= p["height_m"] <= 1.85
        assert len(p["path"]) == (1 if p["kind"] == "standing" else 2)
        if p["kind"] == "walking":
            assert 0.5 <= p["speed_mps"] <= 1.4
    sc = load(out)
    assert len(sc.frames) == FRAMES and sc.poses.shape == (FRAMES, 4, 4)
    assert len(sc.people) == FRAMES * len(info.people)
    assert sc.info.seed == SEED and np.allclose(sc.K, info.K)
    assert np.array_equal(sc.image(3), cv2.imread(sc.frames[3]))


def test_calibration_files_parse_back_to_the_same_K(written):
    out, info = written
    K = np.array(info.K)
    assert K[0, 1] == 0 and K[1, 0] == 0 and K[2].tolist() == [0, 0, 1]
    with open(os.path.join(out, "calib.txt")) as handle:
        line = handle.read().splitlines()[0]
    assert line.startswith("P0: ")
    P = np.array([float(v) for v in line[4:].split()]).reshape(3, 4)
    assert np.allclose(P[:, :3], K) and np.all(P[:, 3] == 0)
    for name in ("calib.txt", "camera_info.yaml"):
        cam = load_calibration(os.path.join(out, name))
        assert (cam.fx, cam.fy, cam.cx, cam.cy) == (K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    with open(os.path.join(out, "camera_info.yaml")) as handle:
        data = yaml.safe_load(handle)
    assert (data["image_width"], data["image_height"]) == (640, 480)
    assert isinstance(data["camera_name"], str) and data["distortion_model"] == "plumb_bob"
    for key, shape in (("camera_matrix", (3, 3)), ("distortion_coefficients", (1, 5)),
                       ("rectification_matrix", (3, 3)), ("projection_matrix", (3, 4))):
        assert (data[key]["rows"], data[key]["cols"]) == shape
        assert len(data[key]["data"]) == shape[0] * shape[1]
    assert np.allclose(np.reshape(data["camera_matrix"]["data"], (3, 3)), K)
    assert np.allclose(np.reshape(data["projection_matrix"]["data"], (3, 4))[:, :3], K)
    assert not any(data["distortion_coefficients"]["data"])
    assert np.allclose(np.reshape(data["rectification_matrix"]["data"], (3, 3)), np.eye(3))


def test_camera_height_is_constant_and_the_camera_only_turns_about_the_vertical(written):
    out, info = written
    sc = load(out)
    assert 0.4 <= info.camera_height_m <= 1.2
    assert np.allclose(sc.poses[0], np.eye(4))
    for T in sc.poses:
        R = T[:3, :3]
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-8)
        assert np.allclose(R[1], [0, 1, 0]) and np.allclose(R[:, 1], [0, 1, 0])
        assert abs(T[1, 3]) < 1e-12           # camera always at y = 0: floor at +height
    for row in sc.people:
        assert row.y == pytest.approx(info.camera_height_m, abs=1e-4)


# --- determinism -----------------------------------------------------------------------

def test_same_seed_same_scenario_and_fewer_frames_are_a_prefix(written, built):
    """``written`` (FRAMES frames) and ``built`` (the natural length) are separate builds."""
    out, info = written
    sc = load(out)
    assert built.scene.frames > FRAMES
    assert np.allclose(built.poses[:FRAMES], sc.poses, atol=1e-8)
    for k in range(FRAMES):
        img, views = built.scene.render(k)
        assert np.array_equal(img, sc.image(k)), k
        rows = sc.people_in(k)
        assert [r.person_id for r in rows] == [v.pid for v in views]
        for r, v in zip(rows, views):
            assert r.visible == pytest.approx(v.visible, abs=1e-4)
            assert (r.box is None) == (v.box is None)
            if r.box is not None:
                assert np.allclose(r.box, v.box, atol=0.0051)
    walls = built.to_world(built.scene.plan.walls.reshape(-1, 2)).reshape(-1, 2, 2)
    assert np.allclose(walls, info.walls, atol=1e-9)
    assert built.scene.h == pytest.approx(info.camera_height_m, abs=1e-6)


def test_different_seeds_give_different_scenarios(built, vtest_path):
    other = build_scene(SEED + 1, frames=2, video=vtest_path)
    a, b = built.scene, other.scene
    assert a.h != b.h
    assert a.plan.walls.shape != b.plan.walls.shape or not np.allclose(a.plan.walls, b.plan.walls)
    assert [p.path.tolist() for p in a.people] != [p.path.tolist() for p in b.people]
    assert not np.array_equal(a.render(0)[0], b.render(0)[0])


# --- exact geometry --------------------------------------------------------------------

@pytest.mark.parametrize("k", [0, 6, 11])
def test_floor_walls_and_ceiling_where_the_ground_truth_says(written, built, k):
    out, info = written
    sc = load(out)
    K, T, h = sc.K, sc.poses[k], info.camera_height_m
    img, views, buf = built.scene.render(k, buffers=True)
    assert np.array_equal(img, sc.image(k))        # the buffers describe the written frame
    v, u = np.mgrid[0:info.height, 0:info.width]
    depth = buf.depth.astype(np.float64)
    # every floor pixel back-projects onto the plane y = camera height, ceiling likewise
    for surface, plane_y in ((FLOOR, h), (CEILING, h - info.ceiling_height_m)):
        m = buf.surface == surface
        assert m.sum() > (1000 if surface == FLOOR else -1)
        if not m.any():
            continue
        pw = _back_project(K, T, u[m], v[m], depth[m])
        assert np.max(np.abs(pw[:, 1] - plane_y)) < 1e-4
    # every wall pixel lies on its wall (from scenario.json), between floor and ceiling
    m = buf.surface == WALL
    pw = _back_project(K, T, u[m], v[m], depth[m])
    seg = info.walls[buf.index[m]]
    a, b = seg[:, 0], seg[:, 1]
    xz = pw[:, [0, 2]]
    s = np.clip(np.sum((xz - a) * (b - a), axis=1) / np.sum((b - a) ** 2, axis=1), 0, 1)
    assert np.max(np.linalg.norm(a + s[:, None] * (b - a) - xz, axis=1)) < 2e-3
    assert np.all(pw[:, 1] <= h + 1e-3) and np.all(pw[:, 1] >= h - info.ceiling_height_m - 1e-3)
    # independent of the buffers' depths: floor points in front of the camera, projected with
    # the ground-truth pose and K, are floor where no wall of the plan is in between
    rng = np.random.default_rng(k)
    pc = np.stack([rng.uniform(-3, 3, 4000), np.full(4000, h), rng.uniform(0.6, 12.0, 4000)], axis=1)
    uv = _project(K, pc)
    inside = (uv[:, 0] > 0) & (uv[:, 0] < info.width - 1) & (uv[:, 1] > 0) & (uv[:, 1] < info.height - 1)
    pc, uv = pc[inside], uv[inside]
    pw = pc @ T[:3, :3].T + T[:3, 3]
    blocked = _crosses_walls(np.repeat(T[[0, 2], 3][None, :], len(pw), 0), pw[:, [0, 2]], info.walls)
    ui, vi = np.round(uv[:, 0]).astype(int), np.round(uv[:, 1]).astype(int)
    # the pixel's centre is up to half a pixel away: compare depths at the centre's own ray
    # only where the point is not within a pixel of a floor/wall edge
    got = buf.surface[vi, ui]
    edge = np.zeros(len(ui), bool)
    for du in (-1, 0, 1):
        for dv in (-1, 0, 1):
            ss = buf.surface[np.clip(vi + dv, 0, info.height - 1), np.clip(ui + du, 0, info.width - 1)]
            edge |= (ss != got)
    clear = ~blocked & ~edge
    hidden = blocked & ~edge
    assert clear.sum() > 100 and hidden.sum() > 100
    assert np.all(np.isin(got[clear], [FLOOR, PERSON]))
    assert np.all(got[hidden] != FLOOR)
    floor_here = clear & (got == FLOOR)
    zc = h * K[1, 1] / (vi[floor_here] - K[1, 2])      # the floor's depth at that pixel centre
    assert np.allclose(buf.depth[vi[floor_here], ui[floor_here]], zc, rtol=1e-5)
    assert np.allclose(zc, pc[floor_here, 2], rtol=2.0 / (vi[floor_here] - K[1, 2]).min() + 1e-3)


def test_foot_point_projects_to_the_bottom_centre_of_the_box(built, sampled):
    K = scenario_generator.intrinsics(built.scene.cam)
    h = built.scene.h
    checked = 0
    for k, views in sampled.items():
        T = built.poses[k]
        for view in views:
            if view.box is None or view.visible < 1.0:    # whole: nothing clipped or hidden
                continue
            x, z = built.to_world(view.foot)[0]
            u, v = _project(K, _world_to_camera(T, np.array([x, h, z])))
            x1, y1, x2, y2 = view.box
            assert abs(u - (x1 + x2) / 2.0) <= 1.0 and abs(v - y2) <= 1.0, (k, view)
            checked += 1
    assert checked >= 10


def test_people_stand_or_walk_and_are_seen_from_several_places(built, sampled):
    scene = built.scene
    frames = sorted(sampled)
    for p in scene.people:
        feet = np.array([[v.foot for v in sampled[k] if v.pid == p.pid][0] for k in frames])
        steps = np.linalg.norm(np.diff(feet, axis=0), axis=1)
        if p.kind == "standing":
            assert np.all(steps == 0)
        else:   # 3 frames apart: at most 0.3 s at the walker's speed
            assert steps.max() > 0.05 and steps.max() <= 0.3 * p.speed + 1e-6
        seen_at = [k for k in frames if [v for v in sampled[k] if v.pid == p.pid][0].visible >= 0.5]
        assert len(seen_at) >= 3, p.pid
        if p.kind == "standing" and p.pid != built.reacquired["person_id"]:
            pos = scene.positions[seen_at]
            spread = np.max(np.linalg.norm(pos[:, None] - pos[None], axis=2))
            assert spread >= 1.0, (p.pid, spread)


def test_one_is_seen_lost_while_the_camera_turns_away_and_seen_again(built):
    r = built.reacquired
    assert r["seen_frame"] < r["away_frame"] < r["back_frame"] < built.scene.frames
    pid = r["person_id"]
    assert built.scene.people[pid].kind == "standing"
    seen = [built.scene.render(r[key])[1][pid].visible for key in ("seen_frame", "away_frame", "back_frame")]
    assert seen[0] > 0.3 and seen[1] == 0.0 and seen[2] > 0.3
    yaw = built.scene.yaws
    assert abs(yaw[r["away_frame"]] - yaw[r["seen_frame"]]) > np.radians(90)


# --- writing safely, CLI ---------------------------------------------------------------

def test_atomic_write_and_no_overwrite_without_asking(tmp_path, vtest_path, monkeypatch):
    _memo_build(monkeypatch)
    out = str(tmp_path / "sc")
    generate(out, seed=SEED, frames=2, video=vtest_path)
    marker = os.path.join(out, "marker")
    open(marker, "w").close()
    with pytest.raises(InputError, match="already holds a scenario"):
        generate(out, seed=SEED, frames=2, video=vtest_path)
    assert os.path.exists(marker)

    def interrupt(done, total):
        if done == 1:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):          # interrupted: the old scenario stays
        generate(out, seed=SEED, frames=2, video=vtest_path, overwrite=True, progress=interrupt)
    assert os.path.exists(marker)
    with pytest.raises(KeyboardInterrupt):          # nothing at all where there was nothing
        generate(str(tmp_path / "new"), seed=SEED, frames=2, video=vtest_path, progress=interrupt)
    assert not os.path.exists(str(tmp_path / "new"))
    generate(out, seed=SEED, frames=2, video=vtest_path, overwrite=True)
    assert not os.path.exists(marker) and len(load(out).frames) == 2
    assert sorted(os.listdir(str(tmp_path))) == ["sc"]   # no .tmp-/.old- folders left
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="holds no scenario"):
        generate(str(other), seed=SEED, frames=2, video=vtest_path, overwrite=True)
    assert (other / "notes.txt").read_text() == "mine"


def test_bad_arguments_are_input_errors(tmp_path, vtest_path):
    with pytest.raises(InputError, match="seed"):
        generate(str(tmp_path / "a"), seed=-1, video=vtest_path)
    with pytest.raises(InputError, match="frames"):
        generate(str(tmp_path / "a"), seed=0, frames=0, video=vtest_path)
    with pytest.raises(InputError, match="video not found"):
        generate(str(tmp_path / "a"), seed=0, video=str(tmp_path / "missing.avi"))
    assert not os.path.exists(str(tmp_path / "a"))


def test_cli(tmp_path, written, vtest_path, monkeypatch, capsys):
    out, _ = written
    cmd = [sys.executable, "-m", "rescue_vslam.scenario"]
    done = subprocess.run(cmd + ["--help"], env=cli_env(), capture_output=True, text=True)
    assert done.returncode == 0 and "--seed" in done.stdout and "--out" in done.stdout
    done = subprocess.run(cmd + ["--seed", "1", "--out", out, "--video", vtest_path], env=cli_env(),
                          capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.startswith("error:") and "--overwrite" in done.stderr
    from rescue_vslam.scenario.__main__ import main
    _memo_build(monkeypatch)
    target = str(tmp_path / "cli")
    assert main(["--seed", str(SEED), "--out", target, "--frames", "2", "--video", vtest_path,
                 "--quiet"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("scenario=") and "frames=2" in line and "render_s=" in line
    assert len(glob.glob(os.path.join(target, "images", "*.png"))) == 2


# --- detection -------------------------------------------------------------------------

def _iou(a, b) -> float:
    iw = min(a[2], b[2]) - max(a[0], b[0])
    ih = min(a[3], b[3]) - max(a[1], b[1])
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)


def test_yolo_finds_the_standing_people(built, vtest_path, detector):
    """Slow-ish (~20 s): every 6th frame of two seeds through YOLO11n. A standing person
    whose ground-truth box is >= 60 px tall and >= 80 % visible counts as found when a
    detection overlaps it with IoU >= 0.5."""
    recalls = []
    for b in (built, build_scene(SEED + 2, video=vtest_path)):
        kinds = {p.pid: p.kind for p in b.scene.people}
        found = total = 0
        for k in range(0, b.scene.frames, 6):
            img, views = b.scene.render(k)
            targets = [v for v in views if kinds[v.pid] == "standing" and v.box is not None
                       and v.visible >= 0.8 and v.box[3] - v.box[1] >= 60]
            if not targets:
                continue
            dets = [(d.x1, d.y1, d.x2, d.y2) for d in detector.detect(img)]
            for v in targets:
                total += 1
                found += max([_iou(v.box, d) for d in dets] + [0.0]) >= 0.5
        assert total >= 10
        recalls.append(found / float(total))
    print("YOLO recall on standing people: %s" % ", ".join("%.3f" % r for r in recalls))
    assert min(recalls) >= 0.85
