"""The one exception type for bad user input (files, parameters, calibration)."""

from typing import Optional


class InputError(Exception):
    """Bad input from the user: the message is one line that names the file or key at fault.

    The CLI prints it as ``error: <message>`` and exits with status 2; nodes log it and exit.
    An error about one configuration key also carries it: ``key`` (e.g. ``"min_conf"``) and
    ``problem``, the message without the key's name (``"must be a number in [0, 1], got 2"``),
    so the ROS layer can name the parameter ``/node/key`` without reading the text.
    """

    def __init__(self, message: str = "", key: Optional[str] = None,
                 problem: Optional[str] = None) -> None:
        super().__init__(message)
        self.key = key
        self.problem = message if problem is None else problem

    def __reduce__(self):
        return (type(self), (str(self), self.key, self.problem))
