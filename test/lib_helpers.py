"""Paths and environment shared by the library tests (a uniquely named module: test/slam has
a conftest.py of its own, so ``from conftest import ...`` would be ambiguous)."""

import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SRC = os.path.join(ROOT, "src")
SHARED = os.environ.get("RESCUE_SHARED", os.path.join(os.path.dirname(ROOT), "shared"))


def cli_env() -> dict:
    """The environment for running ``python -m rescue_vslam`` from a test."""
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return env
