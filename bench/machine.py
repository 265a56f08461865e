"""What machine a benchmark ran on (every figure is reported with it)."""

import os
import platform

import numpy as np


def machine() -> dict:
    cpu = ""
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": cpu or platform.machine(), "cores": os.cpu_count(),
            "python": platform.python_version(), "platform": platform.platform(),
            "numpy": np.__version__}


def machine_line() -> str:
    m = machine()
    return "%s, %s CPU(s), %s, Python %s" % (m["cpu"], m["cores"], m["platform"], m["python"])
