"""Parameters of the detection-and-planning pipeline: defaults from ``config/rescue.yaml``,
overrides from a user YAML file or a dict (ROS params), every value validated by key."""

import math
import os
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Tuple

import yaml

from rescue_vslam.errors import InputError
from rescue_vslam.paths import package_file

DEFAULT_CONFIG_PATH = package_file("config", "rescue.yaml")


class Config(NamedTuple):
    model_path: Optional[str]
    min_conf: float
    classes: List[int]
    grid_rows: int
    grid_cols: int
    nav_rows: int
    nav_cols: int
    w_conf: float
    w_path: float
    w_dist: float
    start_px: Optional[List[float]]


KEYS = Config._fields


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_grid_size(key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError("config key '%s': must be an integer >= 1, got %r" % (key, value))
    return value


def _check_weight(key: str, value: Any) -> float:
    if not _is_number(value) or value < 0:
        raise InputError("config key '%s': must be a number >= 0, got %r" % (key, value))
    return float(value)


def _check_min_conf(key: str, value: Any) -> float:
    if not _is_number(value) or not 0.0 <= value <= 1.0:
        raise InputError("config key '%s': must be a number in [0, 1], got %r" % (key, value))
    return float(value)


def _check_classes(key: str, value: Any) -> List[int]:
    if isinstance(value, int) and not isinstance(value, bool):
        value = [value]
    if (not isinstance(value, (list, tuple)) or not value
            or any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in value)):
        raise InputError("config key '%s': must be a non-empty list of class ids >= 0, got %r"
                         % (key, value))
    return [int(v) for v in value]


def _check_start_px(key: str, value: Any) -> Optional[List[float]]:
    if value is None:
        return None
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(_is_number(v) and v >= 0 for v in value)):
        raise InputError("config key '%s': must be null or [x, y] with x, y >= 0, got %r"
                         % (key, value))
    return [float(value[0]), float(value[1])]


def check_optional_path(key: str, value: Any) -> Optional[str]:
    """A path (``~`` expanded) or None for null / empty; anything else names the key."""
    if value is None or value == "":
        return None
    if not isinstance(value, str):
        raise InputError("config key '%s': must be a path or null, got %r" % (key, value))
    return os.path.expanduser(value)


_CHECKS = {
    "model_path": check_optional_path,
    "min_conf": _check_min_conf,
    "classes": _check_classes,
    "grid_rows": _check_grid_size,
    "grid_cols": _check_grid_size,
    "nav_rows": _check_grid_size,
    "nav_cols": _check_grid_size,
    "w_conf": _check_weight,
    "w_path": _check_weight,
    "w_dist": _check_weight,
    "start_px": _check_start_px,
}


def read_yaml_mapping(path: str, what: str = "config") -> Dict[str, Any]:
    """A YAML file whose top level is a mapping (an empty file is an empty mapping)."""
    if not os.path.isfile(path):
        raise InputError("%s file not found: %s" % (what, path))
    try:
        with open(path, "r") as handle:
            data = yaml.safe_load(handle)
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("%s file unreadable: %s (%s)" % (what, path, exc))
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else "syntax error"
        raise InputError("%s file is not valid YAML: %s (%s)" % (what, path, first))
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise InputError("%s file must hold a mapping of keys: %s" % (what, path))
    return data


def validate(values: Mapping[str, Any], source: str = "config") -> Config:
    """A Config from a complete mapping; unknown or missing keys and bad values raise InputError."""
    unknown = sorted(set(values) - set(KEYS))
    if unknown:
        raise InputError("unknown config key '%s' in %s (known: %s)"
                         % (unknown[0], source, ", ".join(KEYS)))
    missing = [k for k in KEYS if k not in values]
    if missing:
        raise InputError("config key '%s' missing in %s" % (missing[0], source))
    return Config(**{k: _CHECKS[k](k, values[k]) for k in KEYS})


def merge_config_layers(keys, defaults_path: str, override_path: Optional[str] = None,
                        overrides: Optional[Mapping[str, Any]] = None,
                        what: str = "default config") -> Tuple[Dict[str, Any], str]:
    """Defaults from ``defaults_path``, then the keys of ``override_path``, then ``overrides``;
    an override key not in ``keys`` is an InputError. Returns the values and their sources."""
    values = read_yaml_mapping(defaults_path, what)
    sources = [defaults_path]
    if override_path is not None:
        user = read_yaml_mapping(override_path, "config")
        unknown = sorted(set(user) - set(keys))
        if unknown:
            raise InputError("unknown config key '%s' in %s" % (unknown[0], override_path))
        values.update(user)
        sources.append(override_path)
    if overrides:
        unknown = sorted(set(overrides) - set(keys))
        if unknown:
            raise InputError("unknown config key '%s'" % unknown[0])
        values.update(overrides)
    return values, " + ".join(sources)


def load_config(override_path: Optional[str] = None,
                overrides: Optional[Mapping[str, Any]] = None,
                defaults_path: str = DEFAULT_CONFIG_PATH) -> Config:
    """Defaults from ``config/rescue.yaml``, then keys of ``override_path``, then ``overrides``."""
    values, source = merge_config_layers(KEYS, defaults_path, override_path, overrides)
    return validate(values, source)
