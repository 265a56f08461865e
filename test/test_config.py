import dataclasses
import typing

import pytest
import yaml
from hypothesis import given, strategies as st

from rescue_vslam.errors import InputError
from rescue_vslam.params.loader import KEYS, SLAM_KEYS, load_config, load_section
from rescue_vslam.params.schema import (DEFAULTS_FILES, NODE_SECTIONS, Config, SlamNodeParams,
                                        SlamParams, render_defaults_file)
from rescue_vslam.paths import package_file
from rescue_vslam_ros import params as ros_params
from schema_strategies import as_loaded, inside, key_settings, outside


def write(tmp_path, data, name="c.yaml"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return str(path)


def test_defaults_are_the_papers():
    c = load_config()
    assert (c.min_conf, c.classes, c.grid_rows, c.grid_cols, c.nav_rows, c.nav_cols) == (
        0.25, [0], 3, 3, 30, 30)
    assert (c.w_conf, c.w_path, c.w_dist, c.start_px, c.model_path) == (0.6, 0.3, 0.1, None, None)
    assert list(KEYS) == ["model_path", "min_conf", "classes", "model_sha256", "grid_rows", "grid_cols",
                          "nav_rows", "nav_cols", "w_conf", "w_path", "w_dist", "start_px"]


def test_override_file_changes_only_its_keys(tmp_path):
    c = load_config(write(tmp_path, {"min_conf": 0.5, "start_px": [10, 20], "classes": [0, 2]}))
    assert c.min_conf == 0.5 and c.start_px == [10.0, 20.0] and c.classes == [0, 2]
    assert c.nav_rows == 30 and c.w_conf == 0.6


@pytest.mark.parametrize("key,value", [
    ("min_conf", 1.5), ("min_conf", -0.1), ("min_conf", "high"), ("w_conf", -1),
    ("w_path", -0.01), ("w_dist", "x"), ("grid_rows", 0), ("grid_cols", 2.5), ("nav_rows", -3),
    ("nav_cols", True), ("classes", []), ("classes", [-1]), ("start_px", [1]),
    ("start_px", "bottom"), ("model_path", 3),
    ("nav_rows", 30000), ("nav_cols", 501), ("grid_rows", 101), ("grid_cols", 10 ** 6),
    ("model_sha256", "abc"),
])
def test_bad_value_names_its_key(tmp_path, key, value):
    with pytest.raises(InputError) as err:
        load_config(write(tmp_path, {key: value}))
    assert "'%s'" % key in str(err.value) and err.value.key == key
    assert "\n" not in str(err.value)


def test_unknown_key_is_rejected(tmp_path):
    with pytest.raises(InputError, match="unknown config key 'min_confidence'") as err:
        load_config(write(tmp_path, {"min_confidence": 0.3}))
    assert err.value.key == "min_confidence" and "did you mean 'min_conf'" in str(err.value)
    with pytest.raises(InputError, match="unknown config key 'speed'") as err:
        load_config(overrides={"speed": 1})
    assert err.value.key == "speed"


@pytest.mark.parametrize("text,message", [
    ("min_conf: [", "not valid YAML"), ("- 1\n- 2\n", "must hold a mapping")])
def test_malformed_file(tmp_path, text, message):
    with pytest.raises(InputError, match=message):
        load_config(write(tmp_path, text))


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="config file not found"):
        load_config(str(tmp_path / "nope.yaml"))


def test_empty_override_file_keeps_defaults(tmp_path):
    assert load_config(write(tmp_path, "")) == load_config()


# --- the schema: every key declared once, the YAML files written from it --------------------

LIBRARY_SECTIONS = [Config] + list(NODE_SECTIONS.values())   # SlamParams: test/slam/test_params


@pytest.mark.parametrize("name", sorted(DEFAULTS_FILES))
def test_defaults_files_are_written_from_the_schema(name):
    path = package_file("config", name)
    with open(path) as handle:
        text = handle.read()
    assert text == render_defaults_file(name), (
        "%s differs from its declarations: ./rescue env python -m rescue_vslam.params.schema"
        % path)
    data = yaml.safe_load(text)
    _, sections = DEFAULTS_FILES[name]
    expected = {}
    for section, cls in sections:
        if section is None:
            expected.update(cls.defaults())
        else:
            expected[section] = cls.defaults()
    assert data == expected   # exactly the schema's keys with exactly its defaults


def test_every_section_of_the_files_is_declared():
    declared = [cls for _, sections in DEFAULTS_FILES.values() for _, cls in sections]
    assert sorted(c.__name__ for c in declared) == sorted(
        c.__name__ for c in [Config, SlamParams] + list(NODE_SECTIONS.values()))
    assert list(NODE_SECTIONS) == ["camera_node", "slam_node", "detector_node", "planner_node",
                                   "recorder_node", "survivor_node", "image_decompressor"]


@pytest.mark.parametrize("cls", [Config, SlamParams] + list(NODE_SECTIONS.values()),
                         ids=lambda c: c.__name__)
def test_declarations(cls):
    """Typed, frozen, one-line meanings, and the declared defaults are valid values."""
    assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
    hints = typing.get_type_hints(cls)
    assert set(hints) == set(cls.keys())
    for spec in cls.specs():
        assert spec.doc and "\n" not in spec.doc and len(spec.doc) <= 90, spec.name
    made = cls()
    assert made.as_dict() == cls.defaults()
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(made, cls.keys()[0], made.as_dict()[cls.keys()[0]])


def _load(cls, name, value):
    """Through the layered loader: the declared defaults, then ``{name: value}`` on top."""
    return load_section(cls, ("defaults", cls.defaults()), overrides={name: value})


@pytest.mark.parametrize("cls,name", [(c, n) for c in LIBRARY_SECTIONS for n in c.keys()])
@key_settings(25)
@given(data=st.data())
def test_every_key_range_is_enforced(cls, name, data):
    spec = cls.spec(name)
    good = data.draw(inside(spec), label="inside")
    loaded = getattr(_load(cls, name, good), name)
    assert loaded == as_loaded(spec, good)
    assert type(loaded) is type(as_loaded(spec, good))
    bad = data.draw(outside(spec), label="outside")
    with pytest.raises(InputError) as err:
        _load(cls, name, bad)
    assert err.value.key == name
    assert "'%s'" % name in str(err.value) and "\n" not in str(err.value)


def test_a_made_or_replaced_object_is_checked():
    with pytest.raises(InputError) as err:
        Config(min_conf=1.5)
    assert err.value.key == "min_conf"
    c = load_config()
    assert c.replace(w_path=0.5).w_path == 0.5 and c.w_path == 0.3
    with pytest.raises(InputError) as err:
        c.replace(nav_rows=0)
    assert err.value.key == "nav_rows"
    with pytest.raises(InputError, match="unknown config key 'nav_row' .*'nav_rows'") as err:
        c.replace(nav_row=3)
    assert err.value.key == "nav_row"


def test_layers_and_the_error_names_the_file(tmp_path):
    user = write(tmp_path, {"w_conf": 2.0, "w_dist": 0.2})
    c = load_config(user, {"w_conf": 0.7})
    assert (c.w_conf, c.w_dist, c.w_path) == (0.7, 0.2, 0.3)   # overrides > user > defaults
    bad = write(tmp_path, {"w_dist": -1}, "bad.yaml")
    with pytest.raises(InputError, match="config key 'w_dist' in .*bad.yaml: must be") as err:
        load_config(bad)
    assert err.value.key == "w_dist" and err.value.problem.startswith("must be a number >= 0")


def test_missing_key_in_the_defaults_file(tmp_path):
    defaults = yaml.safe_load(open(package_file("config", "rescue.yaml")))
    del defaults["nav_cols"]
    path = write(tmp_path, defaults, "defaults.yaml")
    with pytest.raises(InputError, match="config key 'nav_cols' missing in .*defaults.yaml") as err:
        load_config(defaults_path=path)
    assert err.value.key == "nav_cols"


# --- the ROS layer's checking, without a ROS master ------------------------------------------

ROS_KEYS = [(node, n) for node, cls in NODE_SECTIONS.items() for n in cls.keys()]


@pytest.mark.parametrize("section,name", ROS_KEYS)
@key_settings(15)
@given(data=st.data())
def test_ros_params_name_the_parameter(section, name, data):
    node = "/robot1/my_" + section
    spec = NODE_SECTIONS[section].spec(name)
    good = data.draw(inside(spec), label="inside")
    params = ros_params.check_params(node, section, {name: good})
    assert getattr(params, name) == as_loaded(spec, good)
    bad = data.draw(outside(spec, ros=True), label="outside")
    with pytest.raises(InputError) as err:
        ros_params.check_params(node, section, {name: bad})
    assert err.value.key == name
    assert str(err.value).startswith("parameter %s/%s: must be " % (node, name))


def test_ros_params_defaults_types_and_unknown_names():
    camera = ros_params.check_params("/camera_node", "camera_node", {"source": 0, "rate": 5})
    assert camera.source == "0" and camera.rate == 5.0 and isinstance(camera.rate, float)
    assert ros_params.check_params("/slam_node", "slam_node", {}) == SlamNodeParams()
    with pytest.raises(InputError, match=r"^parameter /planner/maks: unknown \(known: ") as err:
        ros_params.check_params("/planner", "planner_node", {"maks": "x.png"}, KEYS)
    assert err.value.key == "maks"
    # the pipeline's keys (and ~config) only where the node takes them
    ros_params.check_params("/planner_node", "planner_node", {"min_conf": 0.5, "config": ""},
                            KEYS)
    for private in ({"min_conf": 0.5}, {"config": "c.yaml"}):
        with pytest.raises(InputError, match="unknown"):
            ros_params.check_params("/camera_node", "camera_node", private)
    ros_params.check_params("/slam_node", "slam_node", {"orb_features": 1000}, SLAM_KEYS)
    with pytest.raises(InputError, match="^parameter /slam_node/config: unknown"):
        ros_params.check_params("/slam_node", "slam_node", {"config": "c.yaml"}, SLAM_KEYS)


def test_ros_library_config_names_the_parameter(tmp_path):
    c = ros_params.check_library_config("/det", {"min_conf": 0.5, "model_path": "", "rate": 3})
    assert c.min_conf == 0.5 and c.model_path is None
    with pytest.raises(InputError) as err:
        ros_params.check_library_config("/det", {"min_conf": 2.0})
    assert str(err.value) == "parameter /det/min_conf: must be a number in [0, 1], got 2.0"
    assert err.value.key == "min_conf"
    # a bad value in the file of ~config: the file's param, the key still attached
    user = write(tmp_path, {"w_path": -1.0, "nav_rows": 10})
    with pytest.raises(InputError, match=r"^parameter /det/config: config key 'w_path' in ") as err:
        ros_params.check_library_config("/det", {"config": user})
    assert err.value.key == "w_path"
    # ... unless the private param overrides it
    c = ros_params.check_library_config("/det", {"config": user, "w_path": 0.4})
    assert (c.w_path, c.nav_rows) == (0.4, 10)
    with pytest.raises(InputError, match="^parameter /det/config: config file not found"):
        ros_params.check_library_config("/det", {"config": str(tmp_path / "none.yaml")})


def test_ros_slam_params_name_the_parameter(tmp_path):
    p = ros_params.check_slam_params("/slam", {"orb_features": 1000, "cloud_every": 2})
    assert p.orb_features == 1000
    with pytest.raises(InputError, match=r"^parameter /slam/orb_features: must be an integer") \
            as err:
        ros_params.check_slam_params("/slam", {"orb_features": 5})
    assert err.value.key == "orb_features"
    with pytest.raises(InputError, match="^parameter /slam/slam_config: config file not found"):
        ros_params.check_slam_params("/slam", {}, str(tmp_path / "none.yaml"))
