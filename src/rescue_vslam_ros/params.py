"""Node parameters: config/ros.yaml's section of the node as defaults, overridden by private
ROS params of the same names; the library's keys (config/rescue.yaml) as private params too.
A bad value is an InputError that names the parameter."""

import math
from typing import Any, Dict, Iterable

import rospy

from rescue_vslam.errors import InputError
from rescue_vslam.params.loader import KEYS as LIBRARY_KEYS
from rescue_vslam.params.loader import load_config, read_yaml_mapping
from rescue_vslam.paths import package_file

ROS_DEFAULTS_PATH = package_file("config", "ros.yaml")


def node_defaults(section: str) -> Dict[str, Any]:
    """The defaults of one node (its section of config/ros.yaml)."""
    data = read_yaml_mapping(ROS_DEFAULTS_PATH, "ROS defaults")
    values = data.get(section)
    if not isinstance(values, dict):
        raise InputError("%s has no '%s' section" % (ROS_DEFAULTS_PATH, section))
    return dict(values)


def _type_ok(default: Any, value: Any) -> bool:
    if default is None:
        return True
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, (int, float)):
        return (isinstance(value, (int, float)) and not isinstance(value, bool)
                and math.isfinite(value) and (isinstance(default, float) or isinstance(value, int)))
    if isinstance(default, str):
        return isinstance(value, (str, int)) and not isinstance(value, bool)
    if isinstance(default, list):
        return isinstance(value, list)
    return True


def param_name(key: str) -> str:
    return rospy.resolve_name("~" + key)


def bad_param(key: str, problem: str) -> InputError:
    return InputError("parameter %s: %s" % (param_name(key), problem))


def read_params(section: str, library_keys: Iterable[str] = ()) -> Dict[str, Any]:
    """The node's private parameters: config/ros.yaml's ``section`` as defaults, overridden by
    private ROS params of the same names (type-checked against the default). A private param
    the node does not know is an error, so a typo does not pass silently."""
    defaults = node_defaults(section)
    known = set(defaults) | set(library_keys) | {"config"}
    prefix = rospy.get_name().rstrip("/") + "/"
    for name in rospy.get_param_names():
        if name.startswith(prefix):
            key = name[len(prefix):].split("/")[0]
            if key not in known:
                raise InputError("parameter %s%s: unknown (known: %s)"
                                 % (prefix, key, ", ".join(sorted(known))))
    values = {}
    for key, default in defaults.items():
        value = rospy.get_param("~" + key, default)
        if not _type_ok(default, value):
            raise bad_param(key, "must be a %s like the default %r, got %r"
                            % (type(default).__name__, default, value))
        if isinstance(default, float) and isinstance(value, int):
            value = float(value)
        if isinstance(default, str) and isinstance(value, int):
            value = str(value)
        values[key] = value
    return values


def read_library_config(keys: Iterable[str] = LIBRARY_KEYS):
    """The library Config: config/rescue.yaml, then the YAML file in ``~config`` if set, then
    the private params named like its keys. A bad value is an InputError naming the param."""
    overrides = {}
    for key in keys:
        if rospy.has_param("~" + key):
            overrides[key] = rospy.get_param("~" + key)
    path = rospy.get_param("~config", "") or None
    try:
        return load_config(path, overrides)
    except InputError as exc:
        text = str(exc)
        for key in overrides:
            if "'%s'" % key in text:
                raise InputError("parameter %s: %s" % (param_name(key), text))
        if path is not None:
            raise InputError("parameter %s: %s" % (param_name("config"), text))
        raise


def require(condition: bool, key: str, problem: str) -> None:
    if not condition:
        raise bad_param(key, problem)


def load_yaml(path: str, what: str) -> Dict[str, Any]:
    return read_yaml_mapping(path, what)
