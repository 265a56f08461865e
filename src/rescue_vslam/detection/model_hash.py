"""The SHA-256 of a model, checked before anything loads it (config key ``model_sha256``).

A model is code: Ultralytics loads a ``.pt`` with pickle, which can run anything, and evaluates
strings of an export's ``metadata.yaml``. Pinning the hash makes a swapped or tampered model an
input error before Ultralytics opens it.

- A model file: the SHA-256 of its bytes, what ``sha256sum FILE`` prints.
- An export folder (OpenVINO, TensorRT, ...): the SHA-256 of the listing that
  ``(cd FOLDER && find . -type f | LC_ALL=C sort | xargs sha256sum) | sha256sum`` makes (every
  file under it, symbolic links followed, so metadata.yaml is covered too).

``python -m rescue_vslam.detection.model_hash PATH`` prints the value to put in the config.
"""

import hashlib
import os
import sys
from typing import List, Optional

from rescue_vslam.errors import InputError

CHUNK = 1 << 20


def file_sha256(path: str) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(CHUNK), b""):
            digest.update(block)
    return digest.hexdigest()


def folder_files(path: str) -> List[str]:
    """Every file under ``path`` as ``./relative/name``, in byte order (find | LC_ALL=C sort)."""
    names = []
    for root, dirs, files in os.walk(path, followlinks=True):
        for name in files:
            full = os.path.join(root, name)
            if os.path.isfile(full):
                names.append("./" + os.path.relpath(full, path).replace(os.sep, "/"))
    return sorted(names, key=os.fsencode)


def model_sha256(path: str) -> str:
    """The model's hash as described above (a file or an export folder)."""
    if os.path.isdir(path):
        listing = "".join("%s  %s\n" % (file_sha256(os.path.join(path, name[2:])), name)
                          for name in folder_files(path))
        return hashlib.sha256(listing.encode("utf-8", "surrogateescape")).hexdigest()
    return file_sha256(path)


def check_model_sha256(path: str, expected: Optional[str]) -> None:
    """Nothing when ``expected`` is None or the model's hash; else an InputError naming the
    config key ``model_sha256``."""
    if not expected:
        return
    try:
        actual = model_sha256(path)
    except OSError as exc:
        problem = "cannot hash the model %s (%s)" % (path, exc.strerror or exc)
    else:
        if actual.lower() == expected.lower():
            return
        problem = ("the model %s has SHA-256 %s, not %s (refused before loading it)"
                   % (path, actual, expected.lower()))
    raise InputError("config key 'model_sha256': " + problem, key="model_sha256",
                     problem=problem)


def main(argv: Optional[List[str]] = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        sys.stderr.write("usage: python -m rescue_vslam.detection.model_hash MODEL\n")
        return 2
    if not os.path.exists(args[0]):
        sys.stderr.write("error: model not found: %s\n" % args[0])
        return 2
    print(model_sha256(args[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
