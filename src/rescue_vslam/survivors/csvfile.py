"""survivors.csv (docs/interfaces.md §6): one row per confirmed survivor, written whole to a temporary
file in the same folder, fsync'd and renamed into place, so a reader never sees half a file.
(The module is not called ``csv`` so that it never shadows the standard library's.)"""

import csv
import io
from typing import Iterable, List

import numpy as np

from rescue_vslam.io.outputs import atomic_write_bytes
from rescue_vslam.survivors.tracker import Survivor

SURVIVORS_HEADER = ["id", "x", "y", "z", "first_frame", "last_frame", "frames_seen",
                    "best_confidence", "moving"]


def survivors_csv_text(survivors: Iterable[Survivor]) -> str:
    """The CSV text: the header, then one row per survivor (x, y, z and the confidence with 3
    decimals, ``moving`` as 0 or 1)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(SURVIVORS_HEADER)
    for s in survivors:
        x, y, z = [float(v) for v in np.asarray(s.position, dtype=np.float64).reshape(3)]
        writer.writerow([str(int(s.id)), "%.3f" % x, "%.3f" % y, "%.3f" % z,
                         str(int(s.first_frame)), str(int(s.last_frame)),
                         str(int(s.frames_seen)), "%.3f" % float(s.best_confidence),
                         "1" if s.moving else "0"])
    return buffer.getvalue()


def write_survivors_csv(path: str, survivors: Iterable[Survivor]) -> None:
    """Write ``survivors.csv`` atomically and durably: temp file in the same folder, fsync,
    rename, the folder fsync'd so the rename survives a power loss."""
    atomic_write_bytes(path, survivors_csv_text(survivors).encode(), durable=True)


def read_survivors_csv(path: str) -> List[Survivor]:
    """survivors.csv back into Survivors (positions as written, 3 decimals). Raises
    ValueError when the header is not the agreed one."""
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    if not rows or rows[0] != SURVIVORS_HEADER:
        raise ValueError("%s: not a survivors.csv (header %r)" % (path, rows[0] if rows else None))
    out = []
    for row in rows[1:]:
        if not row:
            continue
        out.append(Survivor(int(row[0]), np.array([float(row[1]), float(row[2]), float(row[3])]),
                            int(row[4]), int(row[5]), int(row[6]), float(row[7]),
                            row[8] == "1"))
    return out


__all__ = ["SURVIVORS_HEADER", "survivors_csv_text", "write_survivors_csv",
           "read_survivors_csv"]
