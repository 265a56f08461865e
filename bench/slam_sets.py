#!/usr/bin/env python3
"""Judge a SLAM change on many runs, not on one: a single 51-frame monocular run is chaotic
(a change that keeps every optimum the same, only the last bits of the arithmetic, moved the
clip from 0.038 to 0.072 m and a 20-run mean by up to 0.04 m; see README, SLAM).

    ./rescue env python -m bench.slam_sets --out out/sets_A.json [--config my_slam.yaml]
    ./rescue env python -m bench.slam_sets --compare out/sets_A.json out/sets_B.json

The runs: the KITTI clip with 60 seeds of +-1 grey level dither, and the ten held-out variants
(bench/kitti_variants.py) clean and with dither seeds 41 and 42: 90 runs, each through the
``./rescue slam`` code path. Results go to ``--out`` as JSON (rewritten atomically after every
run, so an interrupted run keeps what it measured). ``--compare`` prints, over the runs both
files have: the means, the paired mean difference and its standard error, how many runs are
identical, better, worse, and how many have a pose for under 90 % of frames."""

import argparse
import json
import os
import sys
import time
from typing import Dict, List, Optional, Tuple

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

from bench.kitti_variants import VARIANTS, variant_in_temp_folder
from bench.machine import machine_line
from bench.slam_bench import DATA
from rescue_vslam.errors import InputError
from rescue_vslam.io.slam_files import atomic_write

DITHER_RUNS = tuple(range(1, 61))
VARIANT_SEEDS = (0, 41, 42)  # 0: the variant as it is; others: with that dither seed
IDENTICAL_M = 1e-4


def run_names() -> List[Tuple[str, str, int]]:
    """(key, variant name, dither seed) of every run, in the order they are run."""
    runs = [("dither%d" % s, "dither", s) for s in DITHER_RUNS]
    for name in VARIANTS:
        for seed in VARIANT_SEEDS:
            runs.append((name if seed == 0 else "%s+dither%d" % (name, seed),
                         name if seed == 0 else name + "+dither", seed))
    return runs


def shard_runs(shard: Tuple[int, int]) -> List[Tuple[str, str, int]]:
    """The runs of shard K of N: every N-th run, from the K-th."""
    k, n = shard
    return run_names()[k - 1::n]


def paired_summary(a: Dict[str, dict], b: Dict[str, dict], min_pose: float = 0.9) -> dict:
    """Paired comparison of two result sets (key -> {"ate": m, "pose_ratio": r}) over the keys
    both have."""
    keys = sorted(set(a) & set(b))
    if len(keys) < 2:
        raise ValueError("the two result sets share %d runs; need 2 or more" % len(keys))
    xa = np.array([a[k]["ate"] for k in keys])
    xb = np.array([b[k]["ate"] for k in keys])
    d = xb - xa
    same = np.abs(d) < IDENTICAL_M
    return {"runs": len(keys), "mean_a": float(xa.mean()), "mean_b": float(xb.mean()),
            "mean_diff": float(d.mean()), "se_diff": float(d.std(ddof=1) / np.sqrt(len(d))),
            "identical": int(same.sum()), "better": int(np.sum(~same & (d < 0))),
            "worse": int(np.sum(~same & (d > 0))),
            "changed_mean_a": float(xa[~same].mean()) if (~same).any() else None,
            "changed_mean_b": float(xb[~same].mean()) if (~same).any() else None,
            "low_pose_a": sum(1 for k in keys if a[k]["pose_ratio"] < min_pose),
            "low_pose_b": sum(1 for k in keys if b[k]["pose_ratio"] < min_pose)}


def run_sets(out: str, config: Optional[str], only: Optional[int], shard: Tuple[int, int] = (1, 1)
             ) -> dict:
    from rescue_vslam.app.slam_mode import run_slam
    results = {"machine": machine_line(), "config": config, "runs": {}}
    runs = shard_runs(shard)
    runs = runs[:only] if only else runs
    start = time.perf_counter()
    for i, (key, name, seed) in enumerate(runs, 1):
        with variant_in_temp_folder(DATA, name, seed) as paths:
            r = run_slam(paths["images"], paths["calib"], out_dir=None, gt=paths["poses"],
                         config=config)
        results["runs"][key] = {"ate": round(float(r["ate"]), 5),
                                "pose_ratio": round(float(r["pose_ratio"]), 4),
                                "fps": round(float(r["fps"]), 2), "keyframes": r["keyframes"]}
        atomic_write(out, json.dumps(results, indent=1, sort_keys=True))
        print("[%d/%d] %-28s ate %.3f m  pose %3.0f %%  %.1f fps  (%.0f s)" % (
            i, len(runs), key, r["ate"], 100 * r["pose_ratio"], r["fps"],
            time.perf_counter() - start), flush=True)
    ates = [v["ate"] for v in results["runs"].values()]
    print("mean ATE %.3f m over %d runs, <= 0.10 m on %d, pose < 90 %% on %d" % (
        np.mean(ates), len(ates), sum(a <= 0.10 for a in ates),
        sum(v["pose_ratio"] < 0.9 for v in results["runs"].values())))
    return results


def _load_runs(path: str) -> Dict[str, dict]:
    with open(path) as handle:
        data = json.load(handle)
    if not isinstance(data, dict) or not isinstance(data.get("runs"), dict):
        raise ValueError("not a results file of bench/slam_sets.py: %s" % path)
    return data["runs"]


def _load_shards(arg: str) -> Dict[str, dict]:
    runs = {}  # type: Dict[str, dict]
    for path in arg.split(","):
        runs.update(_load_runs(path))
    return runs


def _parse_shard(text: str) -> Tuple[int, int]:
    try:
        k, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise ValueError("--shard must be K/N with integers, got %r" % text)
    if not 1 <= k <= n:
        raise ValueError("--shard K/N needs 1 <= K <= N, got %r" % text)
    return k, n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", help="JSON file for the results of this run of the sets")
    ap.add_argument("--config", help="SLAM config YAML over config/slam.yaml")
    ap.add_argument("--only", type=int, help="the first N runs only (a smoke run)")
    ap.add_argument("--shard", default="1/1", metavar="K/N",
                    help="every N-th run from the K-th (to run N processes side by side: the "
                         "ATEs are the same, the fps are not comparable then)")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"),
                    help="compare two result files (each may be a comma-separated list of shards)")
    args = ap.parse_args(argv)
    try:
        if args.compare:
            s = paired_summary(*(_load_shards(arg) for arg in args.compare))
            print("%d runs: mean ATE %.3f -> %.3f m, paired difference %+.3f m (SE %.3f); "
                  "identical %d, better %d, worse %d; pose < 90 %%: %d -> %d" % (
                      s["runs"], s["mean_a"], s["mean_b"], s["mean_diff"], s["se_diff"],
                      s["identical"], s["better"], s["worse"], s["low_pose_a"], s["low_pose_b"]))
            if s["changed_mean_a"] is not None:
                print("the %d changed runs: %.3f -> %.3f m" % (
                    s["runs"] - s["identical"], s["changed_mean_a"], s["changed_mean_b"]))
            return 0
        if not args.out:
            ap.error("give --out FILE (or --compare A B)")
        if not os.path.isdir(DATA):
            raise ValueError("KITTI clip not found: %s" % DATA)
        run_sets(args.out, args.config, args.only, _parse_shard(args.shard))
        return 0
    except (OSError, ValueError, InputError) as exc:
        print("error: %s" % exc, file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
