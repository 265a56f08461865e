"""Pairing messages of several topics by their header stamp (the image's)."""

import threading
from collections import OrderedDict
from typing import Any, Callable, Sequence

from std_msgs.msg import Header

def stamp_key(header: Header) -> int:
    return header.stamp.to_nsec()


class StampMatcher(object):
    """Messages of several topics that share a header stamp (the image's), handed to a callback
    once every topic has one: a minimal exact-time synchroniser (message_filters' Python module
    is not everywhere). Older unmatched stamps are dropped; ``size`` bounds each queue."""

    def __init__(self, names: Sequence[str], callback: Callable[..., None], size: int = 30):
        self.names = list(names)
        self.callback = callback
        self.size = size
        self.queues = dict((name, OrderedDict()) for name in self.names)
        self.lock = threading.Lock()

    def add(self, name: str, key: int, msg: Any) -> None:
        with self.lock:
            queue = self.queues[name]
            queue[key] = msg
            while len(queue) > self.size:
                queue.popitem(last=False)
            if not all(key in self.queues[n] for n in self.names):
                return
            matched = [self.queues[n][key] for n in self.names]
            for n in self.names:
                q = self.queues[n]
                for old in [k for k in q if k <= key]:
                    del q[old]
        self.callback(*matched)

    def adder(self, name: str) -> Callable[[Any], None]:
        return lambda msg: self.add(name, stamp_key(msg.header), msg)

