"""bench/slam_sets.py: the 90 runs it makes and its paired comparison of two result files."""

import json
import os

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))
from bench import kitti_variants as kv
from bench import slam_sets


def test_the_runs_are_90_distinct_and_every_name_is_a_known_variant():
    runs = slam_sets.run_names()
    assert len(runs) == 90 and len(set(k for k, _, _ in runs)) == 90
    for _, name, seed in runs:
        parts = kv.parts_of(name)  # raises on an unknown part
        assert ("dither" in parts) == (seed != 0)
    assert sum(1 for _, name, _ in runs if name == "dither") == 60


def _results(ates, poses):
    return {"run%d" % i: {"ate": a, "pose_ratio": p} for i, (a, p) in enumerate(zip(ates, poses))}


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(0.01, 2.0), st.floats(0.01, 2.0), st.booleans(),
                          st.floats(0.5, 1.0), st.floats(0.5, 1.0)), min_size=2, max_size=40))
def test_paired_summary_counts_and_means(rows):
    a_ate = [r[0] for r in rows]
    b_ate = [r[0] if r[2] else r[1] for r in rows]  # some runs identical
    a = _results(a_ate, [r[3] for r in rows])
    b = _results(b_ate, [r[4] for r in rows])
    s = slam_sets.paired_summary(a, b)
    d = np.array(b_ate) - np.array(a_ate)
    assert s["runs"] == len(rows)
    assert s["identical"] + s["better"] + s["worse"] == len(rows)
    assert s["identical"] == int(np.sum(np.abs(d) < slam_sets.IDENTICAL_M))
    assert s["better"] == int(np.sum(d <= -slam_sets.IDENTICAL_M))
    assert s["mean_diff"] == pytest.approx(s["mean_b"] - s["mean_a"], abs=1e-12)
    assert s["mean_diff"] == pytest.approx(d.mean(), abs=1e-12)
    assert s["low_pose_a"] == sum(1 for r in rows if r[3] < 0.9)
    assert s["low_pose_b"] == sum(1 for r in rows if r[4] < 0.9)


def test_paired_summary_uses_only_the_shared_runs():
    a = {"x": {"ate": 0.1, "pose_ratio": 1.0}, "y": {"ate": 0.2, "pose_ratio": 1.0},
         "only_a": {"ate": 9.0, "pose_ratio": 0.1}}
    b = {"x": {"ate": 0.3, "pose_ratio": 1.0}, "y": {"ate": 0.2, "pose_ratio": 0.5}}
    s = slam_sets.paired_summary(a, b)
    assert s["runs"] == 2 and s["identical"] == 1 and s["worse"] == 1
    assert s["mean_a"] == pytest.approx(0.15) and s["low_pose_a"] == 0 and s["low_pose_b"] == 1
    assert s["changed_mean_a"] == pytest.approx(0.1) and s["changed_mean_b"] == pytest.approx(0.3)
    with pytest.raises(ValueError, match="share 0 runs"):
        slam_sets.paired_summary(a, {"z": {"ate": 1.0, "pose_ratio": 1.0}})


def test_compare_of_a_file_that_is_not_a_result_exits_2_with_one_line(tmp_path, capsys):
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"runs": _results([0.1, 0.2], [1.0, 1.0])}))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"something": 1}))
    assert slam_sets.main(["--compare", str(bad), str(good)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "bad.json" in err[0]
    assert slam_sets.main(["--compare", str(good), str(good)]) == 0
    assert "identical 2" in capsys.readouterr().out


def test_shards_split_the_runs_without_overlap_and_bad_shards_are_refused():
    all_keys = [k for k, _, _ in slam_sets.run_names()]
    parts = [[key for key, _, _ in slam_sets.shard_runs((k, 3))] for k in (1, 2, 3)]
    assert sorted(sum(parts, [])) == sorted(all_keys)
    assert all(20 <= len(p) <= 40 for p in parts)  # dither runs and variants in every shard
    assert all(any(key.startswith("dither") for key in p) and
               any(not key.startswith("dither") for key in p) for p in parts)
    assert slam_sets._parse_shard("2/3") == (2, 3)
    for bad in ("0/2", "3/2", "a/b", "1"):
        with pytest.raises(ValueError, match="--shard"):
            slam_sets._parse_shard(bad)
