"""Where the package's files are: the source checkout (devel space, plain pytest) or a catkin
install's ``<prefix>/share/rescue_vslam/`` (the library then lives in
``<prefix>/lib/python3/dist-packages/rescue_vslam/``)."""

import os

_MODULE_DIR = os.path.dirname(os.path.realpath(__file__))
# the checkout's root: src/rescue_vslam/ -> src/ -> the package folder
PACKAGE_ROOT = os.path.dirname(os.path.dirname(_MODULE_DIR))


def package_file(*parts: str) -> str:
    """A file of the package's share folder (config/, launch/, ...): the source checkout's,
    else the install space's."""
    source = os.path.join(PACKAGE_ROOT, *parts)
    installed = os.path.join(_MODULE_DIR, "..", "..", "..", "..", "share", "rescue_vslam", *parts)
    if not os.path.exists(source) and os.path.exists(installed):
        return os.path.normpath(installed)
    return source
