"""vision_msgs in the ROS layer without a ROS master: our DetectionArray as a
vision_msgs/Detection2DArray and back (rescue_vslam_ros.conversions), through the messages' own
serialisation; the class filter and min_conf on other detectors' messages; and the nodes'
path where vision_msgs is not installed (rescue_vslam_ros.vision.load, simulated ImportError).
Needs rospy and the workspace's messages (./rescue env / ./rescue test); skipped otherwise."""

import io
import math
import sys
from types import SimpleNamespace

import pytest
from hypothesis import given, settings, strategies as st

try:
    import rospy
    from std_msgs.msg import Header
    import rescue_vslam.msg  # noqa: F401  (the generated messages: in the workspace only)
    from vision_msgs import msg as vm
    from rescue_vslam_ros import conversions, vision
except ImportError as exc:
    pytest.skip("ROS / vision_msgs messages not importable (%s): run through ./rescue env"
                % exc, allow_module_level=True)

from rescue_vslam.detection.detector import make_detection
from rescue_vslam.errors import InputError
from rescue_vslam.planning.sectors import grid_cell, sector_label

W, H = 640, 480


def wire(msg):
    buffer = io.BytesIO()
    msg.serialize(buffer)
    return type(msg)().deserialize(buffer.getvalue())


def header(secs=12, nsecs=345):
    return Header(seq=4, stamp=rospy.Time(secs, nsecs), frame_id="camera_optical")


# quarter pixels: centre = (x1 + x2) / 2 and size = x2 - x1 are exact in binary, so the round
# trip must give back the very same corners (and so the same sector and cell)
quarter = st.integers(min_value=0, max_value=4 * W).map(lambda v: v / 4.0)
boxes = st.lists(
    st.tuples(st.integers(0, 4 * W - 4), st.integers(1, 400), st.integers(0, 4 * H - 4),
              st.integers(1, 400), st.floats(0.0, 1.0), st.sampled_from([0, 0, 2, 15])),
    max_size=8)


def our_array(config, spec):
    dets = [make_detection(cls, "person" if cls == 0 else str(cls), conf, x / 4.0, y / 4.0,
                           min(x + w, 4 * W) / 4.0, min(y + h, 4 * H) / 4.0)
            for x, w, y, h, conf, cls in spec]
    dets.sort(key=lambda d: -d.confidence)
    return conversions.detection_array_msg(header(), W, H, dets, config)


@settings(max_examples=60, deadline=None)
@given(spec=boxes)
def test_vision_round_trip(config, spec):
    ours = our_array(config, spec)
    out = wire(conversions.vision_array_msg(ours, vm))
    assert out.header.stamp == ours.header.stamp and out.header.frame_id == "camera_optical"
    assert len(out.detections) == len(ours.detections)
    for det, sent in zip(ours.detections, out.detections):
        assert sent.header.stamp == ours.header.stamp
        assert [(h.id, h.score) for h in sent.results] == [(det.class_id, det.confidence)]
        assert sent.bbox.center.x == det.cx and sent.bbox.center.y == det.cy
        assert sent.bbox.center.theta == 0.0
        assert sent.bbox.size_x == det.x2 - det.x1 and sent.bbox.size_y == det.y2 - det.y1
        assert sent.source_img.width == 0          # no image copied into every detection
    everything = config.replace(classes=[0, 2, 15], min_conf=0.0)
    back = conversions.detections_from_vision(out, W, H, everything)
    assert back.header.stamp == ours.header.stamp
    assert (back.image_width, back.image_height) == (W, H)
    # the float32 confidence of our message is float64 in vision_msgs: same values, same order
    assert [(d.class_id, d.x1, d.y1, d.x2, d.y2, d.cx, d.cy, d.sector, d.nav_row, d.nav_col)
            for d in back.detections] == \
           [(d.class_id, d.x1, d.y1, d.x2, d.y2, d.cx, d.cy, d.sector, d.nav_row, d.nav_col)
            for d in ours.detections]
    assert [d.confidence for d in back.detections] == [d.confidence for d in ours.detections]


def hyp(cls, score):
    return vm.ObjectHypothesisWithPose(id=cls, score=score)


def detection2d(cx, cy, sx, sy, results, theta=0.0):
    det = vm.Detection2D(results=results)
    det.bbox.center.x, det.bbox.center.y, det.bbox.center.theta = cx, cy, theta
    det.bbox.size_x, det.bbox.size_y = sx, sy
    return det


def test_vision_input_keeps_persons_above_min_conf(config):
    """Another detector's message: best wanted hypothesis per box, min_conf, persons only
    (config.classes = [0]), sorted by confidence, sector and cell computed here."""
    msg = vm.Detection2DArray(header=header(), detections=[
        detection2d(100, 100, 20, 40, [hyp(2, 0.9), hyp(0, 0.6)]),   # a car, or a person: 0.6
        detection2d(600, 400, 30, 60, [hyp(0, 0.8)]),
        detection2d(300, 200, 30, 60, [hyp(0, config.min_conf - 0.01)]),   # below min_conf
        detection2d(320, 240, 30, 60, [hyp(2, 0.99)]),                    # no person at all
        detection2d(320, 240, 30, 60, []),                                # no hypothesis
        detection2d(float("nan"), 240, 30, 60, [hyp(0, 0.9)]),            # no box
    ])
    got = conversions.detections_from_vision(wire(msg), W, H, config)
    assert [(d.class_id, d.label, round(d.confidence, 6)) for d in got.detections] == \
        [(0, "person", 0.8), (0, "person", 0.6)]
    first = got.detections[0]
    assert (first.x1, first.y1, first.x2, first.y2) == (585, 370, 615, 430)
    assert first.sector == sector_label(600, 400, W, H, config.grid_rows, config.grid_cols)
    assert (first.nav_row, first.nav_col) == grid_cell(600, 400, W, H, config.nav_rows,
                                                       config.nav_cols)
    assert got.header.stamp == msg.header.stamp


def test_vision_rotated_box_is_its_bounding_box(config):
    msg = vm.Detection2DArray(detections=[
        detection2d(200, 200, 100, 20, [hyp(0, 0.9)], theta=math.pi / 2)])
    det = conversions.detections_from_vision(msg, W, H, config).detections[0]
    assert det.x1 == pytest.approx(190) and det.x2 == pytest.approx(210)
    assert det.y1 == pytest.approx(150) and det.y2 == pytest.approx(250)
    x1, y1, x2, y2 = vision.box_corners(0, 0, 2, 2, math.pi / 4)
    assert x2 - x1 == pytest.approx(2 * math.sqrt(2)) and y1 == pytest.approx(-math.sqrt(2))


def test_vision_hypothesis_of_vision_msgs_2():
    """vision_msgs 2.x/3.x nests the class (a string) in ``hypothesis``: read it too."""
    new = SimpleNamespace(hypothesis=SimpleNamespace(class_id="0", score=0.7))
    assert vision.hypothesis_id_score(new) == (0, 0.7)
    named = SimpleNamespace(hypothesis=SimpleNamespace(class_id="person", score=0.7))
    assert vision.hypothesis_id_score(named) == (None, 0.7)
    assert vision.hypothesis_id_score(hyp(15, 0.25)) == (15, 0.25)


def test_vision_image_size_from_source_img():
    msg = vm.Detection2DArray(detections=[detection2d(1, 1, 1, 1, [])])
    assert conversions.vision_image_size(msg) is None
    msg.detections.append(detection2d(1, 1, 1, 1, []))
    msg.detections[1].source_img.width, msg.detections[1].source_img.height = 1280, 720
    assert conversions.vision_image_size(msg) == (1280, 720)


# vision_msgs not installed ---------------------------------------------------------------

@pytest.fixture
def no_vision_msgs(monkeypatch):
    """An interpreter where ``import vision_msgs`` fails (None in sys.modules does that)."""
    for name in [n for n in sys.modules if n == "vision_msgs" or n.startswith("vision_msgs.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "vision_msgs", None)
    monkeypatch.setattr(vision, "_said", set())


def test_vision_msgs_present_is_loaded():
    assert vision.load() is vm


def test_without_vision_msgs_nodes_say_so_once(no_vision_msgs):
    said = []
    for _ in range(3):
        assert vision.load(said.append, "detector_node") is None
    assert vision.load(said.append, "planner_node") is None
    assert said == ["detector_node: " + vision.OFF, "planner_node: " + vision.OFF]
    assert "detections/vision is off" in vision.OFF


def test_without_vision_msgs_vision_input_is_a_bad_param(no_vision_msgs, config):
    """~input: vision where vision_msgs is missing: the node's one-line parameter error,
    before it subscribes to anything."""
    with pytest.raises(InputError) as err:
        vision.VisionInput(config, lambda msg: None, "planner_node")
    assert "input" in str(err.value) and "vision_msgs" in str(err.value)
