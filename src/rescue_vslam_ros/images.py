"""sensor_msgs/Image <-> numpy arrays (8-bit encodings; masks also 16-bit and float), and
sensor_msgs/CompressedImage (image_transport's ``compressed``: JPEG or PNG) -> Image."""

from typing import Optional

import numpy as np
from sensor_msgs.msg import CompressedImage, Image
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


# Encodings a mask may come in: (bytes per channel kind, channels). 2 and 4 channels carry
# alpha last (bgra/rgba; the generic 8UC2/16UC2 are read as grey + alpha, 8UC4/16UC4 as
# colour + alpha), which is what rescue_vslam.planning.occupancy.obstacle_pixels expects.
_MASK_ENCODINGS = {
    "mono8": ("u1", 1), "8UC1": ("u1", 1), "mono16": ("u2", 1), "16UC1": ("u2", 1),
    "8UC2": ("u1", 2), "16UC2": ("u2", 2),
    "bgr8": ("u1", 3), "rgb8": ("u1", 3), "8UC3": ("u1", 3),
    "bgr16": ("u2", 3), "rgb16": ("u2", 3), "16UC3": ("u2", 3),
    "bgra8": ("u1", 4), "rgba8": ("u1", 4), "8UC4": ("u1", 4),
    "bgra16": ("u2", 4), "rgba16": ("u2", 4), "16UC4": ("u2", 4),
    "32FC1": ("f4", 1),
}
MASK_ENCODINGS = tuple(sorted(_MASK_ENCODINGS))


def mask_array(msg: Image) -> np.ndarray:
    """A mask message's pixels as an array for the mask rule: H x W (grey), H x W x 2 (grey +
    alpha), x 3 (colour) or x 4 (colour + alpha); uint8, uint16 (either byte order on the
    wire) or float32. A copy, in native byte order. ValueError for other encodings or a
    message whose data does not fit its size."""
    kind = _MASK_ENCODINGS.get(msg.encoding)
    if kind is None:
        raise ValueError("unsupported mask encoding %r (one of %s)"
                         % (msg.encoding, ", ".join(MASK_ENCODINGS)))
    code, channels = kind
    dtype = np.dtype(code).newbyteorder(">" if msg.is_bigendian else "<")
    row_bytes = msg.width * channels * dtype.itemsize
    if msg.step < row_bytes or len(msg.data) < msg.step * msg.height:
        raise ValueError("mask %dx%d %s: step %d / %d bytes do not hold its pixels"
                         % (msg.width, msg.height, msg.encoding, msg.step, len(msg.data)))
    raw = np.frombuffer(msg.data, dtype=np.uint8)[:msg.step * msg.height]
    rows = raw.reshape(msg.height, msg.step)[:, :row_bytes]
    pixels = np.ascontiguousarray(rows).view(dtype).astype(dtype.newbyteorder("="))
    return pixels.reshape(msg.height, msg.width, channels) if channels > 1 \
        else pixels.reshape(msg.height, msg.width)


# image_transport's compressed formats: "jpeg", "png", or "<encoding>; jpeg compressed <enc>"
# (compressed_image_transport); its compressedDepth plugin writes "... compressedDepth ..."
_COMPRESSED_KINDS = ("jpeg", "jpg", "png")


def decompressed_array(msg: CompressedImage) -> np.ndarray:
    """A CompressedImage's pixels, decoded with OpenCV: H x W x 3 (BGR) for colour, H x W
    for grey, uint8. ValueError naming the problem for a format other than JPEG/PNG (e.g.
    compressedDepth), a 16-bit image, or data that does not decode."""
    import cv2
    fmt = (msg.format or "").strip().lower()
    if "compresseddepth" in fmt or (fmt and not any(k in fmt for k in _COMPRESSED_KINDS)):
        raise ValueError("unsupported compressed format %r (jpeg or png only)" % msg.format)
    data = np.frombuffer(msg.data, dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise ValueError("compressed image (format %r, %d bytes) does not decode"
                         % (msg.format, data.size))
    if image.dtype != np.uint8:
        raise ValueError("compressed image is %s, 8-bit only" % image.dtype)
    if image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    elif image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    return image


def decompressed_msg(msg: CompressedImage) -> Image:
    """The Image (bgr8 for colour, mono8 for grey) a CompressedImage holds, with its header
    (stamp and frame_id kept, so pairing by stamp and tf still work)."""
    return image_msg(decompressed_array(msg), msg.header)


def compressed_msg(image: np.ndarray, header: Header, kind: str = "jpeg",
                   quality: int = 90) -> CompressedImage:
    """A CompressedImage as image_transport's compressed plugin sends it (``format`` "bgr8;
    jpeg compressed bgr8" or "...; png compressed ..."), from a BGR or grey uint8 array."""
    import cv2
    image = np.ascontiguousarray(image, dtype=np.uint8)
    encoding = "mono8" if image.ndim == 2 else "bgr8"
    if kind == "jpeg":
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    elif kind == "png":
        ok, data = cv2.imencode(".png", image)
    else:
        raise ValueError("compressed kind %r: jpeg or png" % kind)
    if not ok:
        raise ValueError("OpenCV could not encode the image as %s" % kind)
    return CompressedImage(header=header, format="%s; %s compressed %s" % (encoding, kind, encoding),
                           data=data.tobytes())
