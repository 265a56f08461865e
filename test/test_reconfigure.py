"""dynamic_reconfigure against the params schema: the generated config/Planner.cfg and
config/Detector.cfg (the workspace's rescue_vslam.cfg) have the schema's defaults and lower
bounds and ranges inside the schema's, so the two cannot drift; a request becomes a checked
Config (rescue_vslam_ros.reconfigure), a refused value leaves the Config as it was."""

import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.params.loader import load_config
from rescue_vslam.params.schema import Config
from rescue_vslam_ros import reconfigure


def generated(name):
    cfg = pytest.importorskip("rescue_vslam.cfg.%sConfig" % name,
                              reason="the catkin workspace (./rescue env) builds rescue_vslam.cfg")
    return {k: {"default": cfg.defaults[k], "min": cfg.min[k], "max": cfg.max[k]}
            for k in cfg.defaults}


@pytest.mark.parametrize("name, keys", [
    ("Planner", reconfigure.PLANNER_KEYS + reconfigure.START_KEYS),
    ("Detector", reconfigure.DETECTOR_KEYS)])
def test_cfg_matches_the_schema(name, keys):
    description = generated(name)
    assert sorted(description) == sorted(keys)
    assert reconfigure.check_description(description, Config) == []


def test_check_description_sees_drift():
    good = {"w_conf": {"default": 0.6, "min": 0.0, "max": 10.0},
            "min_conf": {"default": 0.25, "min": 0.0, "max": 1.0},
            "start_x": {"default": -1, "min": -1, "max": 5000}}
    assert reconfigure.check_description(good, Config) == []
    for name, field, value in [("w_conf", "default", 0.5), ("w_conf", "min", -1.0),
                               ("min_conf", "max", 1.5), ("start_x", "default", 0),
                               ("start_x", "min", 0)]:
        bad = {k: dict(v) for k, v in good.items()}
        bad[name][field] = value
        problems = reconfigure.check_description(bad, Config)
        assert len(problems) == 1 and problems[0].startswith(name), (name, field, problems)


def test_server_starts_from_the_nodes_values():
    config = load_config(None, {"w_conf": 0.9, "start_px": [12, 340], "min_conf": 0.4})
    values = reconfigure.server_values(config, reconfigure.PLANNER_KEYS
                                       + reconfigure.START_KEYS + reconfigure.DETECTOR_KEYS)
    assert values == {"w_conf": 0.9, "w_path": 0.3, "w_dist": 0.1, "start_x": 12,
                      "start_y": 340, "min_conf": 0.4}
    assert reconfigure.server_values(load_config(None, {}), ["start_x", "start_y"]) == \
        {"start_x": -1, "start_y": -1}


def test_apply_takes_good_values_and_refuses_bad_ones():
    config = load_config(None, {})
    keys = reconfigure.PLANNER_KEYS + reconfigure.START_KEYS
    new, problem = reconfigure.apply(config, {"w_conf": 2.0, "w_path": 0.0, "w_dist": 0.5,
                                              "start_x": 10, "start_y": 20,
                                              "min_conf": 0.9, "groups": {}}, keys)
    assert problem is None
    assert (new.w_conf, new.w_path, new.w_dist, new.start_px) == (2.0, 0.0, 0.5, [10.0, 20.0])
    assert new.min_conf == config.min_conf          # not one of the keys: untouched
    back, _ = reconfigure.apply(new, {"start_x": -1, "start_y": 20}, keys)
    assert back.start_px is None                    # -1 in either: bottom centre
    kept, problem = reconfigure.apply(new, {"w_conf": -0.5, "w_path": 0.7}, keys)
    assert kept is new and "w_conf" in problem      # refused as a whole
    kept, problem = reconfigure.apply(config, {"min_conf": 1.5}, reconfigure.DETECTOR_KEYS)
    assert kept is config and "min_conf" in problem


@settings(max_examples=100, deadline=None)
@given(st.integers(-1, 4000), st.integers(-1, 4000))
def test_start_round_trip(x, y):
    config, problem = reconfigure.apply(load_config(None, {}), {"start_x": x, "start_y": y},
                                        reconfigure.START_KEYS)
    assert problem is None
    values = reconfigure.server_values(config, reconfigure.START_KEYS)
    if x < 0 or y < 0:
        assert config.start_px is None and values == {"start_x": -1, "start_y": -1}
    else:
        assert config.start_px == [x, y] and values == {"start_x": x, "start_y": y}
