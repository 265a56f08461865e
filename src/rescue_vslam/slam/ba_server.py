"""Entry of the bundle-adjustment worker process (``python -m rescue_vslam.slam.ba_server``):
runs :func:`background_ba.serve`, where the worker's logic is. A module of its own, kept out
of the package's imports, so that runpy runs it cleanly."""

import sys

from rescue_vslam.slam.background_ba import serve

if __name__ == "__main__":
    sys.exit(serve())
