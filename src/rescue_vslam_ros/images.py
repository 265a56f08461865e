"""sensor_msgs/Image <-> numpy arrays (8-bit encodings)."""

from typing import Optional

import numpy as np
from sensor_msgs.msg import Image
from std_msgs.msg import Header

_CHANNELS = {"bgr8": 3, "rgb8": 3, "bgra8": 4, "rgba8": 4, "mono8": 1, "8UC1": 1, "8UC3": 3}


def image_msg(image: np.ndarray, header: Header, encoding: Optional[str] = None) -> Image:
    """sensor_msgs/Image from an 8-bit array (H x W x 3 -> bgr8, H x W -> mono8)."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    msg = Image()
    msg.header = header
    msg.height, msg.width = image.shape[:2]
    channels = 1 if image.ndim == 2 else image.shape[2]
    msg.encoding = encoding or ("mono8" if channels == 1 else "bgr8")
    msg.is_bigendian = 0
    msg.step = msg.width * channels
    msg.data = image.tobytes()
    return msg


def image_array(msg: Image) -> np.ndarray:
    """The message's pixels as an array (no copy), H x W x C or H x W for one channel."""
    channels = _CHANNELS.get(msg.encoding)
    if channels is None:
        raise ValueError("unsupported image encoding %r (8-bit bgr/rgb/mono only)" % msg.encoding)
    flat = np.frombuffer(msg.data, dtype=np.uint8)
    rows = flat.reshape(msg.height, msg.step)[:, :msg.width * channels]
    return rows.reshape(msg.height, msg.width, channels) if channels > 1 else rows


def bgr_array(msg: Image) -> np.ndarray:
    """The message as a writable BGR uint8 array (converted from rgb/mono/alpha encodings)."""
    import cv2
    image = image_array(msg)
    if msg.encoding in ("bgr8", "8UC3"):
        return image.copy()
    if msg.encoding == "rgb8":
        return cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if msg.encoding == "bgra8":
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if msg.encoding == "rgba8":
        return cv2.cvtColor(image, cv2.COLOR_RGBA2BGR)
    return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)


def mono_array(msg: Image) -> np.ndarray:
    """The message as one channel (any non-zero channel counts for a colour mask)."""
    image = image_array(msg)
    return image if image.ndim == 2 else image.max(axis=2)

