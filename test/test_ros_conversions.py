"""The ROS layer's translations without a ROS master: messages built in Python, sent through
their own serialisation (what the wire does: float32 fields come back rounded), converted and
compared. Needs rospy and the generated rescue_vslam messages (the catkin workspace, as
``./rescue test`` and ``./rescue env`` provide); skipped otherwise."""

import io
import math

import numpy as np
import pytest

try:
    import rospy
    from nav_msgs.msg import OccupancyGrid
    from sensor_msgs.msg import Image
    from std_msgs.msg import Header
    import rescue_vslam.msg  # noqa: F401  (the generated messages: in the workspace only)
    from rescue_vslam_ros import conversions, grids, images, stamps
except ImportError as exc:  # no ROS here, or the workspace is not built / sourced
    pytest.skip("ROS messages not importable (%s): run through ./rescue test or ./rescue env"
                % exc, allow_module_level=True)

from rescue_vslam.detection.detector import make_detection
from rescue_vslam.io.outputs import csv_rows
from rescue_vslam.planning import gridmaps
from rescue_vslam.planning.occupancy import obstacle_pixels
from rescue_vslam.planning.plan import plan_frame
from rescue_vslam.viz.overlays import draw_navigation_overlay, draw_sector_overlay

W, H = 768, 576


def wire(msg):
    """The message as a subscriber receives it: serialised and deserialised."""
    buffer = io.BytesIO()
    msg.serialize(buffer)
    return type(msg)().deserialize(buffer.getvalue())


def header(secs=7, nsecs=250):
    return Header(stamp=rospy.Time(secs, nsecs), frame_id="camera_optical")


def person(cx, cy, conf):
    return make_detection(0, "person", conf, cx - 20.3, cy - 50.7, cx + 20.1, cy + 50.2)


def walled():
    occ = np.zeros((30, 30), np.uint8)
    occ[8, 15:] = 1           # the top-right corner closed off
    occ[:9, 15] = 1
    occ[18, 3:20] = 1         # a wall to walk round
    return occ


def assert_same_rows(got, want):
    """CSV rows equal, but for the last digit of score and pixel_dist: the messages carry
    those as float32, which rounds the other way now and then (about 4 rows in 10,000)."""
    assert len(got) == len(want)
    for a, b in zip(got, want):
        assert a[:6] + a[7:8] + a[9:] == b[:6] + b[7:8] + b[9:]
        assert abs(float(a[6]) - float(b[6])) <= 1.5e-4 and abs(float(a[8]) - float(b[8])) <= 0.15


def frame_messages(config, people, occ):
    """What the detector and the planner publish for one frame, as received: the
    DetectionArray, the planner's plan of it, its RecommendationArray and OccupancyGrid."""
    det_msg = wire(conversions.detection_array_msg(header(), W, H, people, config))
    plan = plan_frame(conversions.library_detections(det_msg), W, H, config, occupancy=occ)
    rec_msg = wire(conversions.recommendation_array_msg(det_msg.header, plan))
    geometry = grids.GridGeometry(30, 30, 0.1, 3.0)
    grid_msg = wire(geometry.grid_msg(det_msg.header, gridmaps.occupancy_data(occ)))
    return det_msg, plan, rec_msg, grid_msg


@pytest.fixture
def people():
    # left, centre, top right (closed off), bottom right, above the wall
    return [person(100.4, 300.2, 0.61), person(380.7, 280.1, 0.93), person(700.2, 60.9, 0.82),
            person(650.1, 520.3, 0.44), person(200.6, 330.8, 0.57)]


def test_detections_round_trip(config, people):
    msg = wire(conversions.detection_array_msg(header(), W, H, people, config))
    assert (msg.image_width, msg.image_height, msg.header.frame_id) == (W, H, "camera_optical")
    back = conversions.library_detections(msg)
    assert len(back) == len(people)
    for mine, got, sent in zip(people, back, msg.detections):
        assert (got.class_id, got.label) == (mine.class_id, mine.label)
        assert np.allclose(got[2:], mine[2:], rtol=1e-6)
        assert sent.sector and (sent.nav_row, sent.nav_col) == plan_frame(
            [mine], W, H, config).persons[0].cell


def test_recommendations_carry_the_paths(config, people):
    det_msg, plan, rec_msg, _ = frame_messages(config, people, walled())
    recs = rec_msg.recommendations
    assert [r.rank for r in recs] == [1, 2, 3, 4, 5]
    assert [r.detection_index for r in recs] == [p.index for p in plan.ranked]
    for rec, p in zip(recs, plan.ranked):
        assert rec.reachable == p.reachable
        assert list(zip(rec.path_rows, rec.path_cols)) == (p.path or [])
        if p.reachable:
            assert (rec.path_rows[0], rec.path_cols[0]) == plan.start_cell
            assert (rec.path_rows[-1], rec.path_cols[-1]) == p.cell
            assert rec.path_length == pytest.approx(p.path_length, rel=1e-6)
        else:
            assert math.isnan(rec.path_length)
        assert (rec.target_row, rec.target_col, rec.sector) == (p.cell[0], p.cell[1], p.sector)
    assert not plan.persons[2].reachable            # the closed-off corner


def test_frame_plan_is_the_planners_answer(config, people):
    occ = walled()
    det_msg, plan, rec_msg, grid_msg = frame_messages(config, people, occ)
    rebuilt = conversions.frame_plan(det_msg, rec_msg, grid_msg, config.start_px)
    assert (rebuilt.width, rebuilt.height) == (W, H)
    assert np.array_equal(rebuilt.occupancy, occ)
    assert (rebuilt.start_px, rebuilt.start_cell) == (plan.start_px, plan.start_cell)
    assert len(rebuilt.persons) == len(plan.persons)
    for got, want in zip(rebuilt.persons, plan.persons):
        assert (got.index, got.detection, got.sector, got.cell, got.rank) == (
            want.index, want.detection, want.sector, want.cell, want.rank)
        assert got.path == want.path
        assert got.path_length == want.path_length      # the path's cost, exactly
        assert got.score == pytest.approx(want.score, rel=1e-6)
        assert got.pixel_distance == pytest.approx(want.pixel_distance, rel=1e-6)
    assert rebuilt.target.index == plan.target.index
    assert rebuilt.target_path == plan.target_path
    # what the recorder writes: the same CSV rows and the same pictures
    assert_same_rows(csv_rows(3, rebuilt), csv_rows(3, plan))
    frame = np.random.default_rng(1).integers(0, 255, (H, W, 3), dtype=np.uint8)
    assert np.array_equal(draw_sector_overlay(frame, rebuilt), draw_sector_overlay(frame, plan))
    assert np.array_equal(draw_navigation_overlay(frame, rebuilt),
                          draw_navigation_overlay(frame, plan))
    assert np.array_equal(rebuilt.ensure_cost_field(), plan.ensure_cost_field())


def test_frame_plan_csv_over_many_frames(config):
    """Random frames (0-7 people, random walls): the recorder's CSV rows are the planner's."""
    rng = np.random.default_rng(20)
    for frame in range(60):
        occ = (rng.random((30, 30)) < 0.25).astype(np.uint8)
        people = [person(rng.uniform(30, W - 30), rng.uniform(60, H - 60), rng.uniform(0.25, 1))
                  for _ in range(rng.integers(0, 8))]
        det_msg, plan, rec_msg, grid_msg = frame_messages(config, people, occ)
        rebuilt = conversions.frame_plan(det_msg, rec_msg, grid_msg, config.start_px)
        assert_same_rows(csv_rows(frame, rebuilt), csv_rows(frame, plan))


def test_frame_plan_start_pixel_and_empty_frame(config):
    occ = np.zeros((30, 30), np.uint8)
    det_msg, plan, rec_msg, grid_msg = frame_messages(config, [], occ)
    rebuilt = conversions.frame_plan(det_msg, rec_msg, grid_msg)
    assert rebuilt.persons == () and rebuilt.target is None
    assert rebuilt.start_px == (W / 2.0, H - 1.0)
    moved = conversions.frame_plan(det_msg, rec_msg, occ, [10, 20])   # an array works too
    assert moved.start_px == (10.0, 20.0) and moved.start_cell == (1, 0)


def test_frame_plan_rejects_messages_of_no_plan(config, people):
    det_msg, _, rec_msg, grid_msg = frame_messages(config, people, walled())

    def broken(change):
        recs = wire(rec_msg)
        change(recs.recommendations)
        with pytest.raises(ValueError):
            conversions.frame_plan(det_msg, recs, grid_msg)

    broken(lambda recs: recs.pop())                                  # a person not ranked
    broken(lambda recs: recs.append(recs[0]))                        # one ranked twice
    broken(lambda recs: setattr(recs[0], "detection_index", 9))      # no such detection
    broken(lambda recs: setattr(recs[0], "path_rows", recs[0].path_rows[:-1]))  # rows != cols
    reachable = [r for r in rec_msg.recommendations if r.reachable][0].detection_index

    def no_path(recs):
        rec = [r for r in recs if r.detection_index == reachable][0]
        rec.path_rows, rec.path_cols = [], []
    broken(no_path)                                                  # reachable, no path
    with pytest.raises(ValueError):
        conversions.occupancy_array(OccupancyGrid(data=[0] * 10))    # 10 cells, 0x0 info


def test_occupancy_array_unknown_is_not_free():
    occ = walled()
    grid = wire(grids.GridGeometry(30, 30, 0.1, 3.0).grid_msg(header(),
                                                               gridmaps.occupancy_data(occ)))
    assert np.array_equal(conversions.occupancy_array(grid), occ)
    grid.data = [-1] + list(grid.data[1:])
    assert conversions.occupancy_array(grid)[0, 0] == 1
    assert conversions.occupancy_array(grid).dtype == np.uint8


# images -----------------------------------------------------------------------------------

@pytest.fixture
def picture():
    return np.random.default_rng(5).integers(0, 255, (37, 53, 3), dtype=np.uint8)


def padded(image, encoding, extra=7):
    """An Image message whose rows are ``extra`` bytes longer than the pixels (step > width·C)."""
    rows = image.reshape(image.shape[0], -1)
    data = np.zeros((rows.shape[0], rows.shape[1] + extra), np.uint8)
    data[:, :rows.shape[1]] = rows
    data[:, rows.shape[1]:] = 201                     # garbage in the padding
    return Image(header=header(), height=image.shape[0], width=image.shape[1],
                 encoding=encoding, is_bigendian=0, step=data.shape[1], data=data.tobytes())


def test_image_msg_bgr8_and_mono8(picture):
    msg = wire(images.image_msg(picture, header()))
    assert (msg.encoding, msg.height, msg.width, msg.step) == ("bgr8", 37, 53, 53 * 3)
    assert msg.header.stamp == rospy.Time(7, 250)
    assert np.array_equal(images.image_array(msg), picture)
    out = images.bgr_array(msg)
    assert np.array_equal(out, picture) and out.flags.writeable
    out[0, 0] = 0                                    # a copy, not the message's buffer
    grey = picture[:, :, 1].copy()
    mono = wire(images.image_msg(grey, header()))
    assert (mono.encoding, mono.step) == ("mono8", 53)
    assert np.array_equal(images.image_array(mono), grey)
    assert np.array_equal(images.mask_array(mono), grey)
    assert np.array_equal(images.bgr_array(mono), np.dstack([grey] * 3))


def test_image_rgb8_and_bgra8(picture):
    rgb = wire(images.image_msg(picture[:, :, ::-1], header(), "rgb8"))
    assert rgb.encoding == "rgb8"
    assert np.array_equal(images.image_array(rgb), picture[:, :, ::-1])
    assert np.array_equal(images.bgr_array(rgb), picture)
    alpha = np.full(picture.shape[:2] + (1,), 77, np.uint8)
    bgra = wire(images.image_msg(np.concatenate([picture, alpha], axis=2), header(), "bgra8"))
    assert (bgra.encoding, bgra.step) == ("bgra8", 53 * 4)
    assert np.array_equal(images.bgr_array(bgra), picture)
    # as a mask, alpha 77 (< 128) is transparent: free whatever the colour
    assert np.array_equal(images.mask_array(bgra)[:, :, 3], alpha[:, :, 0])
    assert not obstacle_pixels(images.mask_array(bgra)).any()


def test_image_padded_step(picture):
    msg = wire(padded(picture, "bgr8"))
    assert msg.step == 53 * 3 + 7
    assert np.array_equal(images.image_array(msg), picture)
    assert np.array_equal(images.bgr_array(msg), picture)
    assert np.array_equal(images.bgr_array(wire(padded(picture[:, :, ::-1].copy(), "rgb8"))),
                          picture)
    grey = picture[:, :, 2].copy()
    assert np.array_equal(images.mask_array(wire(padded(grey, "mono8", extra=3))), grey)
    colour_mask = np.zeros_like(picture)
    colour_mask[5:9, 10:20, 2] = 255                 # any non-zero channel counts
    assert np.array_equal(obstacle_pixels(images.mask_array(wire(padded(colour_mask, "bgr8")))),
                          colour_mask.max(axis=2) != 0)


def mask_msg(pixels, encoding, bigendian=False, extra=0):
    """A mask Image of any depth (the bytes as the wire holds them), rows ``extra`` bytes
    longer than the pixels."""
    order = ">" if bigendian else "<"
    data = np.ascontiguousarray(pixels.astype(pixels.dtype.newbyteorder(order)))
    rows = data.view(np.uint8).reshape(pixels.shape[0], -1)
    padded_rows = np.zeros((rows.shape[0], rows.shape[1] + extra), np.uint8)
    padded_rows[:, :rows.shape[1]] = rows
    return Image(header=header(), height=pixels.shape[0], width=pixels.shape[1],
                 encoding=encoding, is_bigendian=int(bigendian), step=padded_rows.shape[1],
                 data=padded_rows.tobytes())


@pytest.mark.parametrize("encoding,dtype,channels", [
    ("mono8", np.uint8, 1), ("8UC1", np.uint8, 1), ("mono16", np.uint16, 1),
    ("16UC1", np.uint16, 1), ("8UC2", np.uint8, 2), ("16UC2", np.uint16, 2),
    ("bgr8", np.uint8, 3), ("rgb8", np.uint8, 3), ("bgr16", np.uint16, 3),
    ("rgb16", np.uint16, 3), ("bgra8", np.uint8, 4), ("rgba8", np.uint8, 4),
    ("8UC4", np.uint8, 4), ("bgra16", np.uint16, 4), ("rgba16", np.uint16, 4),
    ("32FC1", np.float32, 1)])
@pytest.mark.parametrize("bigendian", [False, True])
def test_mask_array_every_encoding(encoding, dtype, channels, bigendian):
    rng = np.random.default_rng(channels)
    shape = (9, 11) + ((channels,) if channels > 1 else ())
    if dtype == np.float32:
        pixels = (rng.random(shape) < 0.3).astype(np.float32) * 0.75
    else:
        top = np.iinfo(dtype).max
        pixels = rng.choice(np.array([0, 1, top // 2, top // 2 + 1, top], dtype), size=shape)
    msg = wire(mask_msg(pixels, encoding, bigendian, extra=5))
    got = images.mask_array(msg)
    assert got.dtype == np.dtype(dtype) and got.dtype.isnative
    assert np.array_equal(got, pixels)
    # the rule on the message equals the rule on the array (alpha last for 2 and 4 channels)
    assert np.array_equal(obstacle_pixels(got), obstacle_pixels(pixels))


def test_rgba8_mask_from_an_image_editor():
    rgba = np.zeros((6, 8, 4), np.uint8)
    rgba[:, :, 3] = 255                              # opaque black: free
    rgba[1, :] = (255, 0, 0, 255)                    # opaque red: obstacle
    rgba[4, :] = (255, 0, 0, 0)                      # transparent red: free
    got = obstacle_pixels(images.mask_array(wire(mask_msg(rgba, "rgba8"))))
    assert got[1].all() and got.sum() == 8


def test_mask_array_refuses_what_it_cannot_read(picture):
    msg = images.image_msg(picture, header())
    msg.encoding = "yuv422"
    with pytest.raises(ValueError, match="yuv422"):
        images.mask_array(msg)
    msg.encoding = "bgr8"
    msg.data = msg.data[:-10]                        # shorter than height x step
    with pytest.raises(ValueError, match="do not hold"):
        images.mask_array(msg)


def test_image_unsupported_encoding(picture):
    msg = images.image_msg(picture, header())
    msg.encoding = "16UC1"
    with pytest.raises(ValueError, match="16UC1"):
        images.image_array(msg)


# stamps -----------------------------------------------------------------------------------

@pytest.fixture
def ros_time():
    """message_filters' synchroniser reads rospy's clock (wall time here, no node)."""
    rospy.rostime.set_rostime_initialized(True)


class Stamped(object):
    def __init__(self, secs, nsecs, name):
        self.header = header(secs, nsecs)
        self.name = name


def test_stamp_matcher_pairs_by_stamp_in_any_order(ros_time):
    seen = []
    matcher = stamps.StampMatcher(["image", "detections"], lambda *m: seen.append(m), size=5)
    assert stamps.stamp_key(header(1, 5)) == 1000000005
    matcher.adder("detections")(Stamped(1, 0, "d1"))
    assert seen == []
    matcher.adder("image")(Stamped(2, 0, "i2"))
    matcher.adder("image")(Stamped(1, 0, "i1"))
    assert [(a.name, b.name) for a, b in seen] == [("i1", "d1")]   # topic order, not arrival
    matcher.adder("detections")(Stamped(2, 0, "d2"))
    assert [(a.name, b.name) for a, b in seen][1:] == [("i2", "d2")]


def test_stamp_matcher_drops_older_and_bounds_queues(ros_time):
    seen = []
    matcher = stamps.StampMatcher(["a", "b", "c"], lambda *m: seen.append(m), size=3)
    for key in (1, 2, 3):
        matcher.add("a", key, "a%d" % key)
        matcher.add("b", key, "b%d" % key)
    matcher.add("c", 2, "c2")                       # matches 2, drops the unmatched 1
    assert seen == [("a2", "b2", "c2")]
    matcher.add("c", 1, "c1")                       # too late: its partners are gone
    assert len(seen) == 1
    for key in range(10, 20):                       # only the newest 3 stay queued
        matcher.add("a", key, "a%d" % key)
    assert list(matcher.queues["a"]) == [17, 18, 19]
    matcher.add("b", 18, "b18")
    matcher.add("c", 18, "c18")
    assert seen[-1] == ("a18", "b18", "c18")
    assert list(matcher.queues["a"]) == [19] and list(matcher.queues["b"]) == []
