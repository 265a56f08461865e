"""What the nodes put on /diagnostics, decided without ROS (rescue_vslam_ros.diagnostics)."""

from hypothesis import given, settings, strategies as st

from rescue_vslam_ros import diagnostics as d


def test_slam_state_levels():
    assert d.slam_state("TRACKING", None, 5.0).level == d.OK
    assert d.slam_state("INITIALISING", 1.0, 5.0).level == d.WARN
    assert d.slam_state("LOST", 2.0, 5.0).level == d.WARN
    lost = d.slam_state("LOST", 6.0, 5.0)
    assert lost.level == d.ERROR and "6.0 s" in lost.message
    assert d.slam_state(None, 1.0, 5.0).level == d.WARN
    assert d.slam_state(None, 10.0, 5.0).level == d.ERROR
    assert ("state", "LOST") in lost.values


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(1, 5), min_size=1, max_size=60), st.integers(0, 1000))
def test_drop_counter_counts_seq_gaps(steps, first):
    counter = d.DropCounter()
    seq = first
    counter.note(seq)
    for step in steps:
        seq += step
        counter.note(seq)
    assert counter.total_seen == len(steps) + 1
    assert counter.total_dropped == sum(s - 1 for s in steps)
    status = counter.status()
    dropped = sum(s - 1 for s in steps)
    assert status.level == (d.WARN if dropped > len(steps) + 1 else d.OK)
    assert counter.status().level == d.OK        # counted per report: nothing new since


def test_drop_counter_new_publisher_and_own_drops():
    counter = d.DropCounter()
    for seq in (10, 11, 12, 1, 2):   # a restarted bag: seq starts again, no drops counted
        counter.note(seq)
    assert counter.total_dropped == 0
    counter.dropped(3)
    assert counter.total_dropped == 3


def test_latency_window():
    window = d.LatencyWindow(warn_ms=100.0, size=3)
    assert window.status().level == d.WARN       # no frames yet
    for ms in (50, 60, 70):
        window.add(ms)
    assert window.status().level == d.OK
    for ms in (200, 300, 400):                   # the window forgets the fast ones
        window.add(ms)
    status = window.status()
    assert status.level == d.WARN and ("max ms", "400.0") in status.values


def test_free_disk():
    mb = 1000 * 1000
    usage = lambda path: (10000 * mb, 0, 800 * mb)   # noqa: E731
    assert d.free_disk("/x", 500, usage=usage).level == d.OK
    low = d.free_disk("/x", 1000, usage=usage)
    assert low.level == d.WARN and "800 MB" in low.message
    assert d.free_disk("/x", 500, "out of space", usage=usage).level == d.ERROR

    def broken(path):
        raise OSError(2, "No such file or directory")
    assert d.free_disk("/nowhere", 500, usage=broken).level == d.ERROR
    assert d.free_disk("/", 0).level == d.OK      # the real disk_usage


class FakeStat(object):
    """diagnostic_updater's DiagnosticStatusWrapper's two methods attach calls."""
    def __init__(self):
        self.level, self.message, self.values = None, None, []

    def summary(self, level, message):
        self.level, self.message = level, message

    def add(self, key, value):
        self.values.append((key, value))


def test_attach_fills_the_status():
    tasks = {}

    class Updater(object):
        def add(self, name, task):
            tasks[name] = task

    d.attach(Updater(), "SLAM state", lambda: d.slam_state("LOST", 9.0, 5.0))
    stat = tasks["SLAM state"](FakeStat())
    assert stat.level == d.ERROR and stat.message.startswith("lost")
    assert ("state", "LOST") in stat.values
