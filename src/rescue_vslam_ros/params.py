"""Node parameters: config/ros.yaml's section of the node as defaults, overridden by private
ROS params of the same names; the library's keys (config/rescue.yaml, config/slam.yaml) as
private params too, over the YAML file in ``~config`` / ``~slam_config``. Every key is declared
in :mod:`rescue_vslam.params.schema` and loaded by :mod:`rescue_vslam.params.loader`; a bad
value is an InputError naming the parameter ``/node/key`` (its ``key`` attribute holds it).

The checking is pure (``check_*``: a node name and a dict of its private params in, typed
parameters out), so it is tested without a ROS master (or rospy); ``read_*`` feed it from
rospy."""

import os
from typing import Any, Dict, Iterable, Mapping, Optional

from rescue_vslam.errors import InputError
from rescue_vslam.params.loader import (KEYS as LIBRARY_KEYS, Config, SlamParams,
                                        load_config, load_node_params, load_params,
                                        read_yaml_mapping)
from rescue_vslam.params.schema import NODE_SECTIONS
from rescue_vslam.params.spec import Section

CONFIG_PARAM = "config"   # the YAML file over config/rescue.yaml, for nodes that take its keys


def full_name(node: str, key: str) -> str:
    """``/node/key`` of a private param of the node ``node`` (a resolved name)."""
    return "%s/%s" % (node.rstrip("/"), key)


def _as_ros_values(cls, values: Mapping[str, Any]) -> Dict[str, Any]:
    """roslaunch's ``<param value="0">`` and ``_source:=0`` make an int of what a string key
    means as text: such ints become strings."""
    names = {s.name for s in cls.specs() if s.item is str and not s.is_list}
    return {k: str(v) if k in names and isinstance(v, int) and not isinstance(v, bool) else v
            for k, v in values.items()}


def _named(node: str, exc: InputError, keys: Iterable[str],
           file_param: Optional[str]) -> InputError:
    """The loader's error as one about ``/node/key`` (the private param whose value was bad)
    or else ``/node/<file_param>`` (the user file); the key stays attached."""
    if exc.key is not None and exc.key in keys:
        return InputError("parameter %s: %s" % (full_name(node, exc.key), exc.problem),
                          key=exc.key, problem=exc.problem)
    if file_param is not None:
        return InputError("parameter %s: %s" % (full_name(node, file_param), exc),
                          key=exc.key, problem=exc.problem)
    return exc


def check_params(node: str, section: str, private: Mapping[str, Any],
                 library_keys: Iterable[str] = ()) -> Section:
    """The node's own parameters (``section`` of config/ros.yaml, overridden by ``private``,
    the node's private params by name): a private param that is neither the section's, nor
    one of ``library_keys`` (nor ``config`` where those are the pipeline's) is an error, so a
    typo does not pass silently."""
    cls = NODE_SECTIONS[section]
    library_keys = set(library_keys)
    takes_config = bool(library_keys & set(LIBRARY_KEYS))
    known = set(cls.keys()) | library_keys | ({CONFIG_PARAM} if takes_config else set())
    for name in sorted(private):
        if name not in known:
            raise InputError("parameter %s: unknown (known: %s)"
                             % (full_name(node, name), ", ".join(sorted(known))), key=name,
                             problem="unknown")
    own = _as_ros_values(cls, {k: v for k, v in private.items() if k in cls.keys()})
    try:
        return load_node_params(section, own, overrides_source="private params")
    except InputError as exc:
        raise _named(node, exc, own, None) from None


def check_library_config(node: str, private: Mapping[str, Any],
                         keys: Iterable[str] = LIBRARY_KEYS) -> Config:
    """The pipeline's Config: config/rescue.yaml, then the YAML file in ``config`` if set,
    then the private params named like its ``keys``."""
    overrides = _as_ros_values(Config, {k: private[k] for k in keys if k in private})
    path = os.path.expanduser(str(private[CONFIG_PARAM])) if private.get(CONFIG_PARAM) else None
    try:
        return load_config(path, overrides)
    except InputError as exc:
        raise _named(node, exc, overrides, CONFIG_PARAM if path else None) from None


def check_slam_params(node: str, private: Mapping[str, Any], slam_config: str = "",
                      file_param: str = "slam_config") -> SlamParams:
    """The SLAM's parameters: config/slam.yaml, then the YAML file ``slam_config`` (the
    node's ``file_param``) if set, then the private params named like its keys."""
    overrides = _as_ros_values(SlamParams, {k: v for k, v in private.items()
                                            if k in SlamParams.keys()})
    path = os.path.expanduser(slam_config) if slam_config else None
    try:
        return load_params(path, overrides)
    except InputError as exc:
        raise _named(node, exc, overrides, file_param if path else None) from None


# rospy -------------------------------------------------------------------------------------

def private_params() -> Dict[str, Any]:
    """The calling node's private params, by name (``~key``: its value)."""
    import rospy
    prefix = rospy.get_name().rstrip("/") + "/"
    names = {name[len(prefix):].split("/")[0] for name in rospy.get_param_names()
             if name.startswith(prefix)}
    return {name: rospy.get_param("~" + name) for name in names}


def _node_name() -> str:
    import rospy
    return rospy.get_name()


def read_params(section: str, library_keys: Iterable[str] = ()) -> Section:
    """The node's own parameters (config/ros.yaml's ``section`` overridden by its private
    params), typed: ``params.buff_size``. See :func:`check_params`."""
    return check_params(_node_name(), section, private_params(), library_keys)


def read_library_config(keys: Iterable[str] = LIBRARY_KEYS) -> Config:
    """The library Config from config/rescue.yaml, ``~config`` and the private params."""
    return check_library_config(_node_name(), private_params(), keys)


def read_slam_params(slam_config: str = "") -> SlamParams:
    """The SLAM's parameters from config/slam.yaml, ``slam_config`` and the private params."""
    return check_slam_params(_node_name(), private_params(), slam_config)


def param_name(key: str) -> str:
    import rospy
    return rospy.resolve_name("~" + key)


def bad_param(key: str, problem: str) -> InputError:
    return InputError("parameter %s: %s" % (param_name(key), problem), key=key, problem=problem)


def require(condition: bool, key: str, problem: str) -> None:
    if not condition:
        raise bad_param(key, problem)


def load_yaml(path: str, what: str) -> Dict[str, Any]:
    return read_yaml_mapping(path, what)
