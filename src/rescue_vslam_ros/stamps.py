"""Pairing messages of several topics by their header stamp (the image's), with
message_filters' TimeSynchronizer (python3-message-filters).

:class:`StampMatcher` keeps the interface the nodes use (named inputs, items that need not be
messages: the recorder pairs ``(index, image)``, the planner its plans) and adds one rule to
the synchroniser's: once a stamp matched, older unmatched stamps are dropped (the inputs come
in stamp order, so their partners will not come any more).
"""

from typing import Any, Callable, Dict, NamedTuple, Sequence

import message_filters
import rospy
from std_msgs.msg import Header


def stamp_key(header: Header) -> int:
    return header.stamp.to_nsec()


class Keyed(NamedTuple):
    """An item under a stamp, as message_filters wants it (``.header.stamp``)."""
    header: Header
    item: Any


def keyed(key: int, item: Any) -> Keyed:
    return Keyed(Header(stamp=rospy.Time(0, int(key))), item)


class StampMatcher(object):
    """Items of several named inputs that share a stamp, handed to ``callback`` (in the order
    of ``names``) once every input has one; ``size`` bounds each input's queue (the oldest
    stamp goes first). Thread-safe (the synchroniser's lock; the callback runs under it)."""

    def __init__(self, names: Sequence[str], callback: Callable[..., None], size: int = 30):
        self.names = list(names)
        self.callback = callback
        self.size = size
        self.inputs = dict((name, message_filters.SimpleFilter()) for name in self.names)
        self.sync = message_filters.TimeSynchronizer([self.inputs[n] for n in self.names], size)
        self.sync.registerCallback(self._matched)

    @property
    def queues(self) -> Dict[str, list]:
        """Each input's waiting stamps (ns), oldest first."""
        with self.sync.lock:
            return dict((name, sorted(t.to_nsec() for t in q))
                        for name, q in zip(self.names, self.sync.queues))

    def add(self, name: str, key: int, msg: Any) -> None:
        self.inputs[name].signalMessage(keyed(key, msg))

    def adder(self, name: str) -> Callable[[Any], None]:
        return lambda msg: self.add(name, stamp_key(msg.header), msg)

    def _matched(self, *items: Keyed) -> None:
        stamp = items[0].header.stamp
        for queue in self.sync.queues:          # (under the synchroniser's lock)
            for old in [t for t in queue if t < stamp]:
                del queue[old]
        self.callback(*[k.item for k in items])
