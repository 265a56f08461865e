"""The background BA pipeline (slam/background_ba.py): a keyframe's BA goes into the map at
its fixed frame, no sooner and no later, or when the next keyframe is mapped first."""

import threading

import numpy as np
import pytest

from rescue_vslam.slam.background_ba import BackgroundBa, BaJob


class FakeWorker:
    """Stands in for the worker process: solves a problem by tagging it."""

    def __init__(self) -> None:
        self.calls = []
        self.closed = False
        self.threads = set()

    def __call__(self, *args):
        self.calls.append(args)
        self.threads.add(threading.current_thread().name)
        return ("solved",) + args

    def close(self) -> None:
        self.closed = True


def _job(name):
    return BaJob([], np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), (name,), 0)


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_a_job_is_applied_exactly_at_its_frame(delay):
    worker = FakeWorker()
    bg = BackgroundBa(worker, delay_frames=delay)
    applied = []
    try:
        job = _job("keyframe at frame 10")
        bg.start(job, frame_index=10)
        for frame in range(11, 20):
            bg.apply_if_due(frame, lambda j, r: applied.append((frame, j, r)))
        assert applied == [(10 + 1 + delay, job, ("solved", "keyframe at frame 10"))]
        assert worker.threads == {"local-ba_0"}  # solved on the pipeline's thread
    finally:
        bg.close()
    assert worker.closed


def test_the_next_keyframe_takes_the_result_before_it_is_due():
    """Mapping keyframe n+1 first puts n's result into the map (finish), then starts n+1's."""
    bg = BackgroundBa(FakeWorker(), delay_frames=5)
    applied = []
    try:
        bg.start(_job("a"), frame_index=10)
        bg.apply_if_due(12, lambda j, r: applied.append(("frame 12", r)))
        assert applied == []
        bg.finish(lambda j, r: applied.append(("keyframe at 13", r)))
        bg.start(_job("b"), frame_index=13)
        for frame in range(14, 20):
            bg.apply_if_due(frame, lambda j, r: applied.append(("frame %d" % frame, r)))
        assert applied == [("keyframe at 13", ("solved", "a")), ("frame 19", ("solved", "b"))]
    finally:
        bg.close()


def test_a_reset_drops_the_pending_result_and_the_end_applies_it():
    bg = BackgroundBa(FakeWorker(), delay_frames=1)
    applied = []
    try:
        bg.start(_job("old map"), frame_index=3)
        bg.discard()
        bg.apply_if_due(100, lambda j, r: applied.append(r))
        assert applied == [] and bg.idle()
        bg.start(_job("last"), frame_index=40)
        bg.stop(lambda j, r: applied.append(r))
        assert applied == [("solved", "last")]
        with pytest.raises(RuntimeError, match="stopped"):
            bg.start(_job("too late"), frame_index=41)
        assert bg.run("global BA") == ("solved", "global BA")  # the worker stays till close
    finally:
        bg.close()
    assert bg.worker is None


def test_a_threaded_system_applies_each_keyframes_ba_at_its_frame(straight_seq, synthetic_camera,
                                                                  monkeypatch):
    """In a threaded run, keyframe k's local BA goes into the map before frame
    k + 1 + ba_apply_delay_frames is tracked, or when the next keyframe comes first."""
    from rescue_vslam.slam import SlamSystem, load_params
    from rescue_vslam.slam.local_mapping import LocalMapper
    delay = 2
    params = load_params(overrides={"threaded": True, "ba_apply_delay_frames": delay})
    now = {"frame": -1}
    mapped = []   # frame of each keyframe local mapping took
    applied = []  # (frame being processed, frame of the BA's keyframe)
    real_process, real_apply = LocalMapper.process, LocalMapper.apply_ba

    def process(self, kf, run_ba=True):
        mapped.append(kf.frame_index)
        return real_process(self, kf, run_ba)

    def apply_ba(self, job, result):
        applied.append((now["frame"], job.kfs[0].frame_index))
        return real_apply(self, job, result)

    monkeypatch.setattr(LocalMapper, "process", process)
    monkeypatch.setattr(LocalMapper, "apply_ba", apply_ba)
    system = SlamSystem(synthetic_camera, params)
    try:
        for i, img in enumerate(straight_seq.images[:30]):
            now["frame"] = i
            system.process(img, i / 10.0)
        now["frame"] = "end"
        system.finish()
    finally:
        system.close()
    init = system.status().init_frame
    pipelined = [(at, kf) for at, kf in applied if at not in (init, "end")]
    assert len(pipelined) >= 3 and len(mapped) >= 4
    for at, kf in pipelined:
        later = [k for k in mapped if k > kf]
        assert at == min(kf + 1 + delay, later[0] if later else 10 ** 9), (at, kf, applied)


# ---- recovery: a failing job or a dead worker does not stop the map ----

class FlakyWorker(FakeWorker):
    """Fails the jobs named in ``fail`` (a solver error), solves the others."""

    def __init__(self, fail) -> None:
        FakeWorker.__init__(self)
        self.fail = set(fail)

    def __call__(self, *args):
        if args[0] in self.fail:
            raise RuntimeError("bundle-adjustment worker failed: IndexError: injected")
        return FakeWorker.__call__(self, *args)


def test_a_failed_job_is_dropped_reported_once_and_the_next_ones_applied():
    lines = []
    bg = BackgroundBa(FlakyWorker({"kf 1", "kf 3"}), delay_frames=0, report=lines.append)
    applied = []
    try:
        for k in range(5):
            bg.start(_job("kf %d" % k), frame_index=10 * k)
            bg.apply_if_due(10 * k + 1, lambda j, r: applied.append(r[1]))
        assert applied == ["kf 0", "kf 2", "kf 4"]
        assert bg.failures == 2 and len(lines) == 1   # once, not per keyframe
        assert "injected" in lines[0] and "not optimised" in lines[0]
        bg.start(_job("kf 3"), frame_index=60)
        bg.stop(lambda j, r: applied.append(r[1]))    # the end: a failed last job is dropped
        assert applied[-1] == "kf 4" and bg.failures == 3
    finally:
        bg.close()


def _kill(worker):
    import os
    import signal
    os.kill(worker.proc.pid, signal.SIGKILL)
    worker.proc.wait()


def test_a_worker_killed_under_a_job_is_started_again_for_the_next():
    """The real worker process, SIGKILLed while it solves: that job is dropped (reported once),
    the next job finds a new worker."""
    from rescue_vslam.slam.background_ba import BaWorker, WorkerDied
    worker = BaWorker()
    first_pid = worker.proc.pid
    lines = []
    bg = BackgroundBa(worker, delay_frames=0, report=lines.append)
    got = []
    try:
        def killed_under_it(job):
            _kill(worker)
            return worker.call("ping")

        bg.submit(_job("a"), killed_under_it, due_frame=1)
        bg.apply_if_due(1, lambda j, r: got.append(r))
        assert got == [] and bg.failures == 1 and len(lines) == 1
        assert "died" in lines[0] and "signal 9" in lines[0]
        bg.submit(_job("b"), lambda job: worker.call("ping"), due_frame=2)
        bg.apply_if_due(2, lambda j, r: got.append(r))
        assert got == ["pong"] and bg.restarts == 1 and worker.proc.pid != first_pid
        # a blocking call (the final global BA) on a worker that died meanwhile reaches a new
        # one: here the solver's own error (no arguments), not a dead pipe
        _kill(worker)
        with pytest.raises(RuntimeError, match="worker failed: TypeError") as info:
            bg.run()
        assert not isinstance(info.value, WorkerDied) and bg.restarts == 2
    finally:
        bg.close()
    assert worker.proc.poll() is not None  # closed: no process left behind


@pytest.mark.parametrize("fault", ["worker killed", "solver raises"])
def test_tracking_and_mapping_go_on_after_the_ba_worker_fails(straight_seq, synthetic_camera,
                                                              monkeypatch, fault):
    """A threaded run whose BA worker is SIGKILLed (or whose solver raises) once the map is
    up: tracking goes on, keyframes keep being added and BA results applied afterwards."""
    from rescue_vslam.slam import SlamSystem, load_params
    from rescue_vslam.slam.background_ba import BaWorker
    from rescue_vslam.slam.local_mapping import LocalMapper
    params = load_params(overrides={"threaded": True})
    applied = []
    real_apply = LocalMapper.apply_ba
    now = {"frame": -1}

    def apply_ba(self, job, result):
        applied.append(now["frame"])
        return real_apply(self, job, result)

    monkeypatch.setattr(LocalMapper, "apply_ba", apply_ba)
    if fault == "solver raises":
        real_call = BaWorker.__call__
        state = {"left": 2}

        def flaky(self, *args):
            if now["frame"] >= 15 and state["left"]:
                state["left"] -= 1
                raise RuntimeError("bundle-adjustment worker failed: injected")
            return real_call(self, *args)

        monkeypatch.setattr(BaWorker, "__call__", flaky)
    system = SlamSystem(synthetic_camera, params)
    lines = []
    system.background.report = lines.append
    poses, keyframes_at = [], {}
    try:
        for i, img in enumerate(straight_seq.images[:40]):
            now["frame"] = i
            if i == 15 and fault == "worker killed":
                _kill(system.background.worker)
            poses.append(system.process(img, i / 10.0))
            keyframes_at[i] = system.status().keyframes
        system.finish()
    finally:
        system.close()
    assert system.status().init_frame < 15
    assert all(T is not None for T in poses[15:]), "tracking stopped after the fault"
    assert keyframes_at[39] > keyframes_at[16] + 1, keyframes_at
    assert any(f > 20 for f in applied if f != -1), applied
    bg = system.background
    assert len(lines) <= 1                       # reported once at most, never per keyframe
    if fault == "solver raises":
        assert bg.failures == 2 and len(lines) == 1 and "injected" in lines[0]
    else:
        assert bg.restarts == 1                  # a new worker, once
