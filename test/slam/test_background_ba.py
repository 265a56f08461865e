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
