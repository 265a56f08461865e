#!/usr/bin/env python3
"""ROS benchmark: the whole demo stack (camera -> SLAM -> detector -> planner -> recorder) on the
default video at its own 10 Hz, measured from outside by a listener node:

- latency image stamp -> ``detections`` and -> ``planner/recommendations`` (receipt time minus
  the image's header stamp), next to the detector's own inference time in the same run
  (``detections/inference_ms``);
- dropped-frame ratio: 1 - frames the recorder wrote / frames the camera published;
- resident memory (RSS, peak over the run, sampled every 0.5 s) of each node (with its child
  processes) and of the whole stack (the nodes, plus rosmaster and rosout).

``run(results)`` (called by bench/run.py) puts them under ``results["ros"]`` and prints a table.
The stack runs in a child process with its own ROS master on a free port and its own ROS_HOME,
so nothing is left running and nothing else is disturbed. ``python -m bench.ros_bench
[--frames N]`` (from the repository root) runs it alone.
"""

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
from bench.machine import machine_line
DEFAULT_FRAMES = 300          # 30 s of the default video at 10 Hz
NODES = ("camera_node", "slam_node", "detector_node", "planner_node", "recorder_node")
TARGETS = {"latency_ratio_max": 1.5, "recorded_ratio_min": 0.8, "stack_rss_mb_max": 1536.0}


def _free_port() -> int:
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    return port


def _stats(values):
    if not values:
        return None
    data = sorted(values)

    def pct(p):
        return data[min(len(data) - 1, int(round(p * (len(data) - 1))))]
    return {"n": len(data), "mean": sum(data) / len(data), "median": pct(0.5), "p90": pct(0.9),
            "max": data[-1]}


# --------------------------------------------------------------------------- child process

def child(frames: int, out_json: str, video: str) -> None:
    """Runs in the child: start the launch, listen, measure, stop the launch, write JSON."""
    port = _free_port()
    env = dict(os.environ)
    env["ROS_MASTER_URI"] = "http://127.0.0.1:%d" % port
    os.environ["ROS_MASTER_URI"] = env["ROS_MASTER_URI"]
    work = tempfile.mkdtemp(prefix="ros_bench_")
    env["ROS_HOME"] = os.path.join(work, "ros")
    out_dir = os.path.join(work, "out")
    args = ["roslaunch", "-p", str(port), "rescue_vslam", "demo.launch", "video:=" + video,
            "max_frames:=%d" % frames, "out_dir:=" + out_dir]
    log = open(os.path.join(work, "launch.log"), "w")
    loadavg_before = list(os.getloadavg())
    t0 = time.time()
    launch = subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT,
                              start_new_session=True)
    try:
        data = listen(launch, frames)
        data["loadavg_before"] = loadavg_before
    finally:
        if launch.poll() is None:
            os.killpg(launch.pid, signal.SIGINT)
            try:
                launch.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(launch.pid, signal.SIGKILL)
        log.close()
    with open(os.path.join(work, "launch.log")) as handle:
        tail = handle.read()[-3000:]
    data["loadavg_after"] = list(os.getloadavg())
    data["launch_exit"] = launch.returncode
    data["wall_s"] = time.time() - t0
    data["launch_log_tail"] = tail if launch.returncode else ""
    csv_path = os.path.join(out_dir, "recommendations.csv")
    data["outputs"] = sorted(os.listdir(out_dir)) if os.path.isdir(out_dir) else []
    data["csv_rows"] = max(0, sum(1 for _ in open(csv_path)) - 1) if os.path.exists(csv_path) else 0
    with open(out_json, "w") as handle:
        json.dump(data, handle)
    shutil.rmtree(work, ignore_errors=True)


def listen(launch, frames: int) -> dict:
    import psutil
    import rosgraph
    import rospy
    from rescue_vslam.msg import DetectionArray, RecommendationArray
    from sensor_msgs.msg import CameraInfo
    from std_msgs.msg import Float32, UInt32

    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            rosgraph.Master("/ros_bench").getPid()
            break
        except Exception:
            time.sleep(0.2)
    rospy.init_node("ros_bench", anonymous=True, disable_signals=True)
    lock = threading.Lock()
    got = {"camera": [], "det_latency": [], "rec_latency": [], "inference": [], "recorded": 0}

    def now_minus(msg):
        return (rospy.Time.now() - msg.header.stamp).to_sec() * 1000.0

    def on_info(msg):
        with lock:
            got["camera"].append(msg.header.stamp.to_sec())

    def on_det(msg):
        value = now_minus(msg)
        with lock:
            got["det_latency"].append(value)

    def on_rec(msg):
        value = now_minus(msg)
        with lock:
            got["rec_latency"].append(value)

    def on_inf(msg):
        with lock:
            got["inference"].append(msg.data)

    def on_count(msg):
        with lock:
            got["recorded"] = max(got["recorded"], msg.data)

    subs = [rospy.Subscriber("camera/camera_info", CameraInfo, on_info, queue_size=50),
            rospy.Subscriber("detections", DetectionArray, on_det, queue_size=50, tcp_nodelay=True),
            rospy.Subscriber("planner/recommendations", RecommendationArray, on_rec, queue_size=50,
                             tcp_nodelay=True),
            rospy.Subscriber("detections/inference_ms", Float32, on_inf, queue_size=50),
            rospy.Subscriber("recorder/frames", UInt32, on_count, queue_size=5)]
    master = rosgraph.Master("/ros_bench")
    procs = {}
    peak = {}
    peak_pss = {}
    tick = 0
    start = time.time()
    while launch.poll() is None and time.time() - start < frames / 10.0 * 3 + 120:
        for name in NODES + ("rosout", "master"):
            if name not in procs:
                try:
                    if name == "master":
                        pid = master.getPid()
                    else:
                        import xmlrpc.client
                        uri = master.lookupNode("/" + name)
                        pid = xmlrpc.client.ServerProxy(uri).getPid("/ros_bench")[2]
                    procs[name] = psutil.Process(pid)
                except Exception:
                    continue
            try:   # a node's own processes count too (SLAM's bundle-adjustment worker)
                proc = procs[name]
                family = [proc] + proc.children(recursive=True)
                rss = pss = 0
                for member in family:
                    try:
                        if tick % 4 == 0:   # PSS reads /proc/PID/smaps: every 2 s
                            info = member.memory_full_info()
                            pss += info.pss
                        else:
                            info = member.memory_info()
                        rss += info.rss
                    except psutil.Error:
                        pass
                peak[name] = max(peak.get(name, 0), rss)
                peak_pss[name] = max(peak_pss.get(name, 0), pss)
            except psutil.Error:
                pass
        tick += 1
        time.sleep(0.5)
    del subs  # the master is gone with the launch: nothing to unregister from
    rospy.signal_shutdown("done")
    with lock:
        published = len(got["camera"])
        recorded = got["recorded"]
        return {
            "frames_published": published,
            "frames_detected": len(got["det_latency"]),
            "frames_planned": len(got["rec_latency"]),
            "frames_recorded": recorded,
            "camera_hz": ((published - 1) / (got["camera"][-1] - got["camera"][0])
                          if published > 1 else None),
            "latency_detections_ms": _stats(got["det_latency"]),
            "latency_recommendations_ms": _stats(got["rec_latency"]),
            "inference_ms": _stats(got["inference"]),
            "rss_mb": dict((k, v / 2.0 ** 20) for k, v in peak.items()),
            "pss_mb": dict((k, v / 2.0 ** 20) for k, v in peak_pss.items()),
        }


# --------------------------------------------------------------------------- parent

def summarise(data: dict) -> dict:
    published = data.get("frames_published") or 0
    recorded = data.get("frames_recorded") or 0
    rss = data.get("rss_mb", {})
    nodes = dict((k, v) for k, v in rss.items() if k in NODES)
    data["recorded_ratio"] = recorded / float(published) if published else None
    data["dropped_ratio"] = 1.0 - data["recorded_ratio"] if published else None
    data["rss_nodes_mb"] = sum(nodes.values())
    data["rss_stack_mb"] = sum(rss.values())
    # PSS shares each shared page (OpenCV, Python, ROS libraries) among the processes using
    # it: the sum is what the stack really occupies; the RSS sum counts shared pages per node
    data["pss_stack_mb"] = sum(data.get("pss_mb", {}).values())
    det, inf = data.get("latency_detections_ms"), data.get("inference_ms")
    data["latency_over_inference"] = (det["median"] / inf["median"]
                                      if det and inf and inf["median"] else None)
    data["targets"] = TARGETS
    data["meets"] = {
        "latency": data["latency_over_inference"] is not None
        and data["latency_over_inference"] <= TARGETS["latency_ratio_max"],
        "recorded": data["recorded_ratio"] is not None
        and data["recorded_ratio"] >= TARGETS["recorded_ratio_min"],
        "memory": bool(rss) and data["rss_stack_mb"] <= TARGETS["stack_rss_mb_max"],
    }
    data["machine"] = machine_line()
    return data


def table(data: dict) -> str:
    def ms(s, key="median"):
        return "-" if not s else "%.1f" % s[key]
    lines = ["ROS stack on the default video (%s frames at %s Hz) -- %s" % (
        data.get("frames_published"), "%.1f" % data["camera_hz"] if data.get("camera_hz") else "?",
        data.get("machine"))]
    lines.append("%-34s %8s %8s %8s" % ("", "median", "p90", "max"))
    for label, key in (("detector inference (ms)", "inference_ms"),
                       ("image -> detections (ms)", "latency_detections_ms"),
                       ("image -> recommendations (ms)", "latency_recommendations_ms")):
        s = data.get(key)
        lines.append("%-34s %8s %8s %8s" % (label, ms(s), ms(s, "p90"), ms(s, "max")))
    ratio = data.get("latency_over_inference")
    lines.append("latency / inference (median): %s (target <= %.1f)"
                 % ("-" if ratio is None else "%.2f" % ratio, TARGETS["latency_ratio_max"]))
    lines.append("frames: published %s, detected %s, planned %s, recorded %s -> %s recorded "
                 "(target >= 80 %%)" % (data.get("frames_published"), data.get("frames_detected"),
                                        data.get("frames_planned"), data.get("frames_recorded"),
                                        "-" if data.get("recorded_ratio") is None
                                        else "%.1f %%" % (100 * data["recorded_ratio"])))
    rss = data.get("rss_mb", {})
    lines.append("peak RSS (MB): " + ", ".join("%s %.0f" % (k, v) for k, v in sorted(rss.items())))
    lines.append("stack RSS: nodes %.0f MB, with master + rosout %.0f MB (target <= %.0f MB); "
                 "stack PSS (shared pages counted once) %.0f MB"
                 % (data.get("rss_nodes_mb", 0), data.get("rss_stack_mb", 0),
                    TARGETS["stack_rss_mb_max"], data.get("pss_stack_mb", 0)))
    if data.get("loadavg_before"):
        lines.append("load average (1 min) before / after the run: %.2f / %.2f"
                     % (data["loadavg_before"][0], data.get("loadavg_after", [0])[0]))
    return "\n".join(lines)


def run(results: dict, frames: int = DEFAULT_FRAMES, video: str = "") -> None:
    """Measure the ROS stack; results["ros"] gets the numbers, stdout a table."""
    video = video or os.environ.get("RESCUE_VSLAM_VIDEO") or os.path.join(
        ROOT, ".cache", "data", "vtest.avi")
    handle, out_json = tempfile.mkstemp(suffix=".json")
    os.close(handle)
    try:
        proc = subprocess.run([sys.executable, "-m", "bench.ros_bench", "--child", out_json,
                               "--frames", str(frames), "--video", video],
                              cwd=ROOT, timeout=frames / 10.0 * 3 + 300)
        with open(out_json) as handle:
            text = handle.read()
        if proc.returncode != 0 or not text:
            results["ros"] = {"error": "ros bench child failed (exit %d)" % proc.returncode}
            print("ROS bench failed (exit %d)" % proc.returncode)
            return
        data = summarise(json.loads(text))
    finally:
        os.unlink(out_json)
    results["ros"] = data
    print(table(data))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=DEFAULT_FRAMES)
    parser.add_argument("--video", default="")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--json", default=None, help="also write the results here")
    args = parser.parse_args()
    if args.child:
        child(args.frames, args.child, args.video)
        return 0
    results = {}
    run(results, args.frames, args.video)
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(results, handle, indent=2)
    return 0 if "error" not in results.get("ros", {}) else 1


if __name__ == "__main__":
    sys.exit(main())
