"""The one layered loader of every configuration (the keys are declared in
:mod:`rescue_vslam.params.schema`): the defaults file config/*.yaml, then a user file (the CLI's
``--config``, a node's ``~config`` or ``~slam_config``), then overrides (CLI flags, private ROS
params). An unknown or missing key or a bad value is an InputError that carries the key
(docs/interfaces.md §1: exit 2, one line naming the file or key)."""

import os
from typing import Any, Dict, List, Mapping, Optional, Tuple, Type, TypeVar

import yaml

from rescue_vslam.errors import InputError
from rescue_vslam.params.schema import KEYS, NODE_SECTIONS, SLAM_KEYS, Config, SlamParams
from rescue_vslam.params.spec import Section, unknown_key
from rescue_vslam.paths import package_file

DEFAULT_CONFIG_PATH = package_file("config", "rescue.yaml")
DEFAULT_SLAM_CONFIG = package_file("config", "slam.yaml")
ROS_DEFAULTS_PATH = package_file("config", "ros.yaml")

__all__ = ["KEYS", "SLAM_KEYS", "Config", "SlamParams", "read_yaml_mapping", "load_section",
           "load_config", "load_params", "load_node_params"]

S = TypeVar("S", bound=Section)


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


def load_section(cls: Type[S], defaults: Tuple[str, Mapping[str, Any]],
                 user_path: Optional[str] = None,
                 overrides: Optional[Mapping[str, Any]] = None,
                 overrides_source: str = "overrides") -> S:
    """``cls`` from the layers: ``defaults`` (its file and the mapping read from it, which
    must hold every key), the keys of the YAML file ``user_path``, then ``overrides``.
    Every layer's keys must be ``cls``'s; the error names the layer and carries the key."""
    layers: List[Tuple[str, Mapping[str, Any]]] = [defaults]
    if user_path is not None:
        layers.append((user_path, read_yaml_mapping(user_path, "config")))
    if overrides:
        layers.append((overrides_source, overrides))
    known = cls.keys()
    values: Dict[str, Any] = {}
    origins: Dict[str, str] = {}
    for source, layer in layers:
        for name in sorted(layer):
            if name not in known:
                raise unknown_key(name, known, source)
        values.update(layer)
        origins.update((name, source) for name in layer)
    return cls.from_mapping(values, defaults[0], origins)


def load_config(override_path: Optional[str] = None,
                overrides: Optional[Mapping[str, Any]] = None,
                defaults_path: str = DEFAULT_CONFIG_PATH) -> Config:
    """The pipeline's Config: config/rescue.yaml, the keys of ``override_path``, ``overrides``."""
    defaults = read_yaml_mapping(defaults_path, "default config")
    return load_section(Config, (defaults_path, defaults), override_path, overrides)


def load_params(override_path: Optional[str] = None,
                overrides: Optional[Mapping[str, Any]] = None,
                defaults_path: str = DEFAULT_SLAM_CONFIG) -> SlamParams:
    """The SLAM's parameters: config/slam.yaml, the keys of ``override_path``, ``overrides``."""
    defaults = read_yaml_mapping(defaults_path, "default SLAM config")
    return load_section(SlamParams, (defaults_path, defaults), override_path, overrides)


def load_node_params(node: str, overrides: Optional[Mapping[str, Any]] = None,
                     defaults_path: str = ROS_DEFAULTS_PATH,
                     overrides_source: str = "overrides") -> Section:
    """A node's parameters (``node`` one of schema.NODE_SECTIONS): its section of
    config/ros.yaml, then ``overrides`` (its private ROS params)."""
    if node not in NODE_SECTIONS:
        raise unknown_key(node, tuple(NODE_SECTIONS), "ROS node sections")
    data = read_yaml_mapping(defaults_path, "ROS defaults")
    section = data.get(node)
    if not isinstance(section, dict):
        raise InputError("%s has no '%s' section" % (defaults_path, node))
    return load_section(NODE_SECTIONS[node], ("%s (%s)" % (defaults_path, node), section),
                        None, overrides, overrides_source)
