"""SLAM parameters: defaults from ``config/slam.yaml``, user overrides, every key validated."""

import math
from typing import Any, Callable, Dict, Mapping, Optional

from rescue_vslam.params.loader import check_optional_path, merge_config_layers
from rescue_vslam.paths import package_file
from rescue_vslam.errors import InputError

DEFAULT_SLAM_CONFIG = package_file("config", "slam.yaml")


def _num(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError("config key '%s': must be a number, got %r" % (key, value))
    return float(value)


def _int_min(lo: int) -> Callable[[str, Any], int]:
    def check(key: str, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise InputError("config key '%s': must be an integer >= %d, got %r" % (key, lo, value))
        return int(value)
    return check


def _range(lo: float, hi: float, lo_open: bool = False) -> Callable[[str, Any], float]:
    def check(key: str, value: Any) -> float:
        v = _num(key, value)
        if v > hi or v < lo or (lo_open and v == lo):
            raise InputError("config key '%s': must be in %s%g, %g], got %r"
                             % (key, "(" if lo_open else "[", lo, hi, value))
        return v
    return check


def _bool(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise InputError("config key '%s': must be true or false, got %r" % (key, value))
    return value


def _opt_positive(key: str, value: Any) -> Optional[float]:
    if value is None:
        return None
    v = _num(key, value)
    if v <= 0:
        raise InputError("config key '%s': must be null or > 0, got %r" % (key, value))
    return v


INF = float("inf")
CHECKS = {
    "orb_features": _int_min(100),
    "orb_scale_factor": _range(1.0, 2.0, lo_open=True),
    "orb_levels": _int_min(1),
    "orb_fast_threshold": _int_min(1),
    "grid_cell_px": _int_min(8),
    "orb_patch_size": _int_min(5),
    "orb_edge_threshold": _int_min(3),
    "init_min_matches": _int_min(8),
    "init_min_points": _int_min(8),
    "init_min_parallax_deg": _range(0.0, 90.0),
    "init_homography_ratio": _range(0.0, 1.0),
    "init_min_consistent": _range(0.0, 1.0),
    "init_agreement_translation_deg": _range(0.0, 180.0),
    "init_agreement_rotation_deg": _range(0.0, 180.0),
    "init_max_reference_age": _int_min(1),
    "metric_depth_prior": _opt_positive,
    "match_max_hamming": _int_min(1),
    "match_ratio": _range(0.0, 1.0, lo_open=True),
    "search_radius_motion": _range(0.0, 1000.0, lo_open=True),
    "search_radius_local": _range(0.0, 1000.0, lo_open=True),
    "pose_from_seasoned_points": _bool,
    "min_tracked_points": _int_min(6),
    "reloc_min_inliers": _int_min(6),
    "reset_when_lost_keyframes": _int_min(0),
    "kf_max_translation": _range(0.0, INF, lo_open=True),
    "kf_max_rotation_deg": _range(0.0, 180.0, lo_open=True),
    "kf_min_tracked_ratio": _range(0.0, 1.0),
    "kf_max_frames": _int_min(1),
    "kf_min_frames": _int_min(1),
    "kf_min_frames_from": _int_min(0),
    "covisible_keyframes": _int_min(1),
    "triangulation_neighbours": _int_min(1),
    "min_triangulation_parallax_deg": _range(0.0, 90.0),
    "triangulation_max_hamming": _int_min(1),
    "triangulation_ratio": _range(0.0, 1.0, lo_open=True),
    "ba_window": _int_min(2),
    "ba_fixed": _int_min(1),
    "ba_iterations": _int_min(1),
    "ba_first_pass_iterations": _int_min(0),
    "ba_min_relative_decrease": _range(0.0, 1.0),
    "ba_huber_px": _range(0.0, 1000.0, lo_open=True),
    "redundant_kf_ratio": _range(0.0, 1.0, lo_open=True),
    "loop_closure": _bool,
    "vocabulary": check_optional_path,
    "loop_min_keyframe_gap": _int_min(1),
    "loop_min_score": _range(0.0, 1.0),
    "loop_consistency": _int_min(1),
    "loop_min_inliers": _int_min(6),
    "final_global_ba": _bool,
    "final_frame_refinement": _bool,
    "threaded": _bool,
    "local_mapping_thread": _bool,
    "ba_apply_delay_frames": _int_min(0),
}
KEYS = tuple(CHECKS)


class SlamParams:
    """Validated parameters as attributes (``params.orb_features`` …)."""

    def __init__(self, values: Mapping[str, Any], source: str = "config") -> None:
        unknown = sorted(set(values) - set(KEYS))
        if unknown:
            raise InputError("unknown config key '%s' in %s" % (unknown[0], source))
        missing = [k for k in KEYS if k not in values]
        if missing:
            raise InputError("config key '%s' missing in %s" % (missing[0], source))
        self._values = {k: CHECKS[k](k, values[k]) for k in KEYS}
        for k, v in self._values.items():
            setattr(self, k, v)

    def as_dict(self) -> Dict[str, Any]:
        return dict(self._values)

    def replace(self, **changes: Any) -> "SlamParams":
        values = self.as_dict()
        values.update(changes)
        return SlamParams(values, "overrides")


def load_params(override_path: Optional[str] = None,
                overrides: Optional[Mapping[str, Any]] = None,
                defaults_path: str = DEFAULT_SLAM_CONFIG) -> SlamParams:
    """Defaults from ``config/slam.yaml``, then keys of ``override_path``, then ``overrides``."""
    values, source = merge_config_layers(KEYS, defaults_path, override_path, overrides,
                                         "default SLAM config")
    return SlamParams(values, source)
