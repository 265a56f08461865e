"""The one exception type for bad user input (files, parameters, calibration)."""


class InputError(Exception):
    """Bad input from the user: the message is one line that names the file or key at fault.

    The CLI prints it as ``error: <message>`` and exits with status 2; nodes log it and exit.
    """
