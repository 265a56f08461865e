"""dynamic_reconfigure of the pipeline keys (config/Planner.cfg, config/Detector.cfg), decided
without ROS: the values a reconfigure server starts from (the node's effective Config, not
the .cfg's defaults, so a ``~config`` file or private params are kept), and a request turned
into a checked Config (rescue_vslam.params.schema: declared once; a value the schema refuses
leaves the Config as it was and the server reports the old value back).

start_px is two ints ``start_x``, ``start_y`` (dynamic_reconfigure has no lists): both >= 0 =
that pixel, either -1 = bottom centre (start_px null)."""

from typing import Any, Dict, Mapping, Optional, Tuple

from rescue_vslam.errors import InputError

PLANNER_KEYS = ("w_conf", "w_path", "w_dist")
START_KEYS = ("start_x", "start_y")
DETECTOR_KEYS = ("min_conf",)
# the names dynamic_reconfigure keeps as private params of the node besides schema keys
EXTRA_PARAMS = START_KEYS


def start_px_of(x: int, y: int) -> Optional[list]:
    if int(x) < 0 or int(y) < 0:
        return None
    return [float(x), float(y)]


def server_values(config, keys) -> Dict[str, Any]:
    """The reconfigure values of ``config`` (what the server starts from)."""
    values = {}   # type: Dict[str, Any]
    for key in keys:
        if key in START_KEYS:
            start = config.start_px
            values[key] = -1 if start is None else int(round(start[START_KEYS.index(key)]))
        else:
            values[key] = getattr(config, key)
    return values


def apply(config, request: Mapping[str, Any], keys) -> Tuple[Any, Optional[str]]:
    """(the new Config, None), or (``config`` unchanged, the problem) when the schema refuses
    a value; only ``keys`` of ``request`` are looked at."""
    changes = {}   # type: Dict[str, Any]
    for key in keys:
        if key in request and key not in START_KEYS:
            changes[key] = request[key]
    if all(k in request for k in START_KEYS) and any(k in keys for k in START_KEYS):
        changes["start_px"] = start_px_of(request["start_x"], request["start_y"])
    try:
        return config.replace(**changes), None
    except InputError as exc:
        return config, str(exc)


def check_description(description: Mapping[str, Mapping[str, Any]], section) -> list:
    """Where a generated .cfg (``{name: {"default": .., "min": .., "max": ..}}``) disagrees
    with the schema class ``section`` (Config): a default other than the schema's, or a range
    reaching outside the schema's. An empty list when they agree."""
    problems = []
    for name, d in sorted(description.items()):
        if name in START_KEYS:
            spec = section.spec("start_px")
            default = spec.default
            want = -1 if default is None else default[START_KEYS.index(name)]
            if d["default"] != want:
                problems.append("%s: default %r, schema %r" % (name, d["default"], want))
            if d["min"] != -1 or (spec.lo is not None and -1 >= spec.lo):
                problems.append("%s: min %r must be -1 (= null, below the schema's %r)"
                                % (name, d["min"], spec.lo))
            if spec.hi is not None and d["max"] > spec.hi:
                problems.append("%s: max %r above the schema's %r" % (name, d["max"], spec.hi))
            continue
        spec = section.spec(name)
        if d["default"] != spec.default:
            problems.append("%s: default %r, schema %r" % (name, d["default"], spec.default))
        if spec.lo is not None and (d["min"] < spec.lo or (spec.lo_open and d["min"] == spec.lo)):
            problems.append("%s: min %r below the schema's %r" % (name, d["min"], spec.lo))
        if spec.lo is not None and d["min"] > spec.lo and not spec.lo_open:
            problems.append("%s: min %r, schema %r" % (name, d["min"], spec.lo))
        if spec.hi is not None and (d["max"] > spec.hi or (spec.hi_open and d["max"] == spec.hi)):
            problems.append("%s: max %r above the schema's %r" % (name, d["max"], spec.hi))
        if d["max"] <= d["min"]:
            problems.append("%s: empty range" % name)
    return problems
