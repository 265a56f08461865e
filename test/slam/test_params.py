import pytest

from rescue_vslam.errors import InputError
from rescue_vslam.params.loader import SLAM_KEYS as KEYS, load_params


def test_defaults_have_every_key():
    p = load_params()
    assert set(p.as_dict()) == set(KEYS)
    assert p.orb_features >= 500 and p.ba_window >= 2


@pytest.mark.parametrize("text, key", [
    ("orb_features: 10\n", "orb_features"),
    ("kf_min_tracked_ratio: 1.5\n", "kf_min_tracked_ratio"),
    ("threaded: yes please\n", "threaded"),
    ("ba_huber_px: -1\n", "ba_huber_px"),
    ("no_such_key: 1\n", "no_such_key"),
    ("orb_scale_factor: 1.0\n", "orb_scale_factor"),
    ("orb_patch_size: 3\n", "orb_patch_size"),
    ("orb_edge_threshold: 2.5\n", "orb_edge_threshold"),
    ("ba_min_relative_decrease: -0.1\n", "ba_min_relative_decrease"),
])
def test_bad_config_names_the_key(tmp_path, text, key):
    path = tmp_path / "slam.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=key) as info:
        load_params(str(path))
    assert "\n" not in str(info.value)


def test_override_file_and_dict(tmp_path):
    path = tmp_path / "slam.yaml"
    path.write_text("orb_features: 1200\nloop_closure: false\n")
    p = load_params(str(path), {"ba_window": 7})
    assert (p.orb_features, p.loop_closure, p.ba_window) == (1200, False, 7)
    with pytest.raises(InputError, match="not valid YAML"):
        bad = tmp_path / "bad.yaml"
        bad.write_text("a: [1, 2\n")
        load_params(str(bad))
