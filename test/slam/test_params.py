import dataclasses
import typing

import pytest
from hypothesis import given, strategies as st

from rescue_vslam.errors import InputError
from rescue_vslam.params.loader import SLAM_KEYS as KEYS, load_params, load_section
from rescue_vslam.params.schema import SlamParams
from schema_strategies import as_loaded, inside, key_settings, outside


def test_defaults_have_every_key():
    p = load_params()
    assert set(p.as_dict()) == set(KEYS)
    assert p.orb_features >= 500 and p.ba_window >= 2
    assert p == SlamParams()   # config/slam.yaml holds the declared defaults


def test_params_are_typed_and_frozen():
    assert dataclasses.is_dataclass(SlamParams)
    hints = typing.get_type_hints(SlamParams)
    assert list(hints) == list(KEYS)
    assert (hints["orb_features"], hints["orb_scale_factor"], hints["loop_closure"]) == (
        int, float, bool)
    assert hints["metric_depth_prior"] == typing.Optional[float]
    p = load_params()
    assert isinstance(p.orb_scale_factor, float) and isinstance(p.orb_features, int)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.orb_features = 10


def test_replace_checks_and_copies():
    p = load_params()
    q = p.replace(orb_features=1000, threaded=False)
    assert (q.orb_features, q.threaded, p.orb_features, p.threaded) == (1000, False, 2000, True)
    with pytest.raises(InputError) as err:
        p.replace(orb_features=10)
    assert err.value.key == "orb_features" and "\n" not in str(err.value)
    with pytest.raises(InputError, match="unknown config key 'orb_feature'") as err:
        p.replace(orb_feature=1000)
    assert err.value.key == "orb_feature"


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
    assert info.value.key == key


@pytest.mark.parametrize("name", KEYS)
@key_settings(25)
@given(data=st.data())
def test_every_key_range_is_enforced(name, data):
    """Through the layered loader (declared defaults, then ``{name: value}``): a value inside
    the declared range is taken, one outside is an InputError that carries the key."""
    spec = SlamParams.spec(name)
    defaults = ("defaults", SlamParams.defaults())
    good = data.draw(inside(spec), label="inside")
    loaded = getattr(load_section(SlamParams, defaults, overrides={name: good}), name)
    assert loaded == as_loaded(spec, good) and type(loaded) is type(as_loaded(spec, good))
    bad = data.draw(outside(spec), label="outside")
    with pytest.raises(InputError) as err:
        load_section(SlamParams, defaults, overrides={name: bad})
    assert err.value.key == name and "'%s'" % name in str(err.value)


def test_override_file_and_dict(tmp_path):
    path = tmp_path / "slam.yaml"
    path.write_text("orb_features: 1200\nloop_closure: false\n")
    p = load_params(str(path), {"ba_window": 7})
    assert (p.orb_features, p.loop_closure, p.ba_window) == (1200, False, 7)
    with pytest.raises(InputError, match="not valid YAML"):
        bad = tmp_path / "bad.yaml"
        bad.write_text("a: [1, 2\n")
        load_params(str(bad))
