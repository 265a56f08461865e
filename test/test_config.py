import pytest
import yaml

from rescue_vslam.params.loader import KEYS, load_config
from rescue_vslam.errors import InputError


def write(tmp_path, data, name="c.yaml"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return str(path)


def test_defaults_are_the_papers():
    c = load_config()
    assert (c.min_conf, c.classes, c.grid_rows, c.grid_cols, c.nav_rows, c.nav_cols) == (
        0.25, [0], 3, 3, 30, 30)
    assert (c.w_conf, c.w_path, c.w_dist, c.start_px, c.model_path) == (0.6, 0.3, 0.1, None, None)
    assert list(KEYS) == ["model_path", "min_conf", "classes", "grid_rows", "grid_cols",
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
])
def test_bad_value_names_its_key(tmp_path, key, value):
    with pytest.raises(InputError) as err:
        load_config(write(tmp_path, {key: value}))
    assert "'%s'" % key in str(err.value)
    assert "\n" not in str(err.value)


def test_unknown_key_is_rejected(tmp_path):
    with pytest.raises(InputError, match="unknown config key 'min_confidence'"):
        load_config(write(tmp_path, {"min_confidence": 0.3}))
    with pytest.raises(InputError, match="unknown config key 'speed'"):
        load_config(overrides={"speed": 1})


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
