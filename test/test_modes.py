"""Image mode and video mode end to end, with the real detector."""

import csv
import os

import cv2
import numpy as np

from rescue_vslam.app.modes import run_image, run_video
from rescue_vslam.io.outputs import CSV_HEADER, REFERENCE_FILES, reference_indices


def current_umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def read_csv(path):
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    return rows[0], rows[1:]


def check_png(path, min_size=(100, 100)):
    image = cv2.imread(path)
    assert image is not None, path
    assert image.shape[0] >= min_size[0] and image.shape[1] >= min_size[1]
    assert image.std() > 5, "blank picture: %s" % path
    return image


def test_image_mode_without_mask(tmp_path, assets_dir, config, detector, capsys):
    out = str(tmp_path / "img")
    plan = run_image(os.path.join(assets_dir, "bus.jpg"), out, config, detector=detector)
    for name in REFERENCE_FILES + ("recommendations.csv",):
        mode = os.stat(os.path.join(out, name)).st_mode
        assert mode & 0o044 == 0o044 & ~current_umask(), "written 0600 (mkstemp's mode)"
    for name in REFERENCE_FILES:
        check_png(os.path.join(out, name))
    sector_map = cv2.imread(os.path.join(out, "sector_map.png"))
    assert sector_map.shape[:2] == (1080, 810)
    header, rows = read_csv(os.path.join(out, "recommendations.csv"))
    assert header == CSV_HEADER
    assert len(rows) == 4 and [r[1] for r in rows] == ["1", "2", "3", "4"]
    assert all(r[0] == "0" and r[7] != "" for r in rows)
    scores = [float(r[6]) for r in rows]
    assert scores == sorted(scores, reverse=True)
    assert sorted(r[2] for r in rows) == sorted(p.sector for p in plan.persons)
    assert [int(r[1]) for r in rows] == [p.rank for p in plan.ranked]
    printed = capsys.readouterr().out
    assert "4 person(s)" in printed and "B1:" in printed and "target: sector" in printed


def test_image_mode_with_mask_blocks_paths(tmp_path, assets_dir, config, detector):
    frame = cv2.imread(os.path.join(assets_dir, "bus.jpg"))
    h, w = frame.shape[:2]
    mask = np.zeros((h, w), np.uint8)
    mask[int(h * 0.75):int(h * 0.8), :] = 255           # a wall across the whole frame
    mask_path = str(tmp_path / "mask.png")
    cv2.imwrite(mask_path, mask)
    out = str(tmp_path / "masked")
    plan = run_image(os.path.join(assets_dir, "bus.jpg"), out, config, mask_path, detector=detector)
    assert plan.occupancy.sum() > 0
    assert plan.occupancy[:, 0].sum() >= 1 and plan.occupancy.all(axis=1).any()
    above = [p for p in plan.persons if p.detection.cy < h * 0.75]
    assert above and all(p.path is None and p.path_length is None for p in above)
    header, rows = read_csv(os.path.join(out, "recommendations.csv"))
    assert any(r[7] == "" for r in rows)                 # unreachable -> empty path length
    free = run_image(os.path.join(assets_dir, "bus.jpg"), str(tmp_path / "free"), config,
                     detector=detector)
    assert all(p.reachable for p in free.persons)


def test_video_mode_30_frames(tmp_path, vtest_path, config, detector):
    out = str(tmp_path / "video")
    seen = []
    count = run_video(vtest_path, out, config, max_frames=30, detector=detector, progress=False,
                      on_frame=lambda i, plan: seen.append(len(plan.persons)))
    assert count == 30
    capture = cv2.VideoCapture(os.path.join(out, "annotated.mp4"))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 30
    ok, first = capture.read()
    assert ok and first.shape[1] == 2 * 768 and first.shape[0] == 576   # side by side
    header, rows = read_csv(os.path.join(out, "recommendations.csv"))
    assert header == CSV_HEADER
    assert sum(min(n, 5) for n in seen) == len(rows)
    assert max(seen) >= 3, "vtest.avi has several people per frame"
    frames = [int(r[0]) for r in rows]
    assert frames == sorted(frames) and set(frames) <= set(range(30))
    for r in rows:
        assert 1 <= int(r[1]) <= 5 and r[2][0] in "ABC" and r[2][1] in "123"
        assert 0.25 <= float(r[5]) <= 1 and 0 <= int(r[9]) < 30 and 0 <= int(r[10]) < 30
    refs = sorted(os.listdir(os.path.join(out, "reference")))
    assert refs == ["frame_%06d" % i for i in (0, 7, 14, 22, 29)]
    assert reference_indices(30) == [0, 7, 14, 22, 29]
    for ref in refs:
        for name in REFERENCE_FILES:
            check_png(os.path.join(out, "reference", ref, name))
    assert not [n for n in os.listdir(out) if n.startswith(".") or "part" in n]


def test_truncated_video_outputs_consistent(tmp_path, vtest_path, config, detector, capsys):
    source = cv2.VideoCapture(vtest_path)
    full = str(tmp_path / "full.avi")
    writer = cv2.VideoWriter(full, cv2.VideoWriter_fourcc(*"MJPG"), 10, (768, 576))
    for _ in range(24):
        writer.write(source.read()[1])
    writer.release()
    data = open(full, "rb").read()
    cut = str(tmp_path / "cut.avi")
    open(cut, "wb").write(data[:len(data) // 2])
    out = str(tmp_path / "out")
    count = run_video(cut, out, config, detector=detector, progress=False)
    assert 0 < count < 24
    assert "truncated" in capsys.readouterr().err
    capture = cv2.VideoCapture(os.path.join(out, "annotated.mp4"))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == count
    _, rows = read_csv(os.path.join(out, "recommendations.csv"))
    assert max(int(r[0]) for r in rows) <= count - 1
    refs = sorted(os.listdir(os.path.join(out, "reference")))
    assert refs == ["frame_%06d" % i for i in reference_indices(count)]
    for ref in refs:
        assert sorted(os.listdir(os.path.join(out, "reference", ref))) == sorted(REFERENCE_FILES)


def test_grey_and_rgba_images_accepted(tmp_path, assets_dir, config, detector):
    colour = cv2.imread(os.path.join(assets_dir, "zidane.jpg"))
    grey = str(tmp_path / "grey.png")
    cv2.imwrite(grey, cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY))
    rgba = str(tmp_path / "rgba.png")
    cv2.imwrite(rgba, cv2.cvtColor(colour, cv2.COLOR_BGR2BGRA))
    assert len(run_image(rgba, str(tmp_path / "a"), config, detector=detector).persons) == 2
    plan = run_image(grey, str(tmp_path / "g"), config, detector=detector)
    assert plan.width == colour.shape[1] and len(plan.persons) >= 1
