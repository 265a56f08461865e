"""CompressedImage -> Image (rescue_vslam_ros.images, used by scripts/image_decompressor):
image_transport's compressed messages as a driver or a bag carries them, sent through their
own serialisation, decoded with OpenCV. Needs the ROS messages (./rescue test or ./rescue env);
skipped otherwise."""

import io

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

try:
    import rospy
    from sensor_msgs.msg import CompressedImage
    from std_msgs.msg import Header
    from rescue_vslam_ros import images
except ImportError as exc:
    pytest.skip("ROS messages not importable (%s): run through ./rescue test or ./rescue env"
                % exc, allow_module_level=True)


def wire(msg):
    buffer = io.BytesIO()
    msg.serialize(buffer)
    return type(msg)().deserialize(buffer.getvalue())


def header():
    return Header(seq=3, stamp=rospy.Time(1234, 567890), frame_id="usb_cam")


def textured(h=48, w=64, seed=1):
    """Smooth colour gradients plus a few blocks: JPEG keeps them within a few grey levels."""
    y, x = np.mgrid[0:h, 0:w]
    image = np.dstack([(x * 255 // max(w - 1, 1)), (y * 255 // max(h - 1, 1)),
                       ((x + y) * 127 // max(w + h - 2, 1))]).astype(np.uint8)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        r, c = rng.integers(0, h - 8), rng.integers(0, w - 8)
        image[r:r + 8, c:c + 8] = rng.integers(0, 255, 3)
    return image


def test_png_is_lossless_and_keeps_the_header():
    picture = np.random.default_rng(0).integers(0, 255, (37, 53, 3), dtype=np.uint8)
    msg = wire(images.compressed_msg(picture, header(), "png"))
    assert msg.format == "bgr8; png compressed bgr8"
    out = images.decompressed_msg(msg)
    assert (out.encoding, out.height, out.width, out.step) == ("bgr8", 37, 53, 53 * 3)
    assert out.header.stamp == rospy.Time(1234, 567890) and out.header.frame_id == "usb_cam"
    assert np.array_equal(images.image_array(wire(out)), picture)


def test_jpeg_colour_order_is_bgr():
    picture = textured()
    msg = wire(images.compressed_msg(picture, header(), "jpeg", quality=95))
    assert msg.format == "bgr8; jpeg compressed bgr8"
    out = images.image_array(images.decompressed_msg(msg))
    assert out.shape == picture.shape
    # lossy, but close; swapped channels would be off by about 100 levels
    assert np.abs(out.astype(int) - picture).mean() < 4.0
    assert np.abs(out.astype(int) - picture[:, :, ::-1]).mean() > 30.0


def test_grey_png_becomes_mono8():
    grey = textured()[:, :, 1].copy()
    msg = wire(images.compressed_msg(grey, header(), "png"))
    assert msg.format == "mono8; png compressed mono8"
    out = images.decompressed_msg(msg)
    assert out.encoding == "mono8"
    assert np.array_equal(images.image_array(out), grey)
    assert images.bgr_array(out).shape == grey.shape + (3,)


@pytest.mark.parametrize("fmt", ["jpeg", "png", "rgb8; jpeg compressed bgr8", "", "JPEG"])
def test_the_format_strings_drivers_send(fmt):
    """Plain "jpeg"/"png" (older drivers), compressed_image_transport's "<enc>; <kind>
    compressed <enc>" and an empty format all decode (OpenCV reads the data's own header)."""
    picture = textured(seed=4)
    ok, data = cv2.imencode(".png" if "png" in fmt else ".jpg", picture)
    assert ok
    msg = wire(CompressedImage(header=header(), format=fmt, data=data.tobytes()))
    out = images.decompressed_array(msg)
    assert out.shape == picture.shape and out.dtype == np.uint8


def test_bgra_png_drops_alpha():
    picture = textured(seed=2)
    bgra = np.dstack([picture, np.full(picture.shape[:2], 9, np.uint8)])
    ok, data = cv2.imencode(".png", bgra)
    msg = CompressedImage(header=header(), format="bgra8; png compressed bgra8",
                          data=data.tobytes())
    assert np.array_equal(images.decompressed_array(msg), picture)


@pytest.mark.parametrize("fmt,data,problem", [
    ("jpeg", b"", "does not decode"),
    ("jpeg", b"\xff\xd8\xff not a jpeg at all", "does not decode"),
    ("16UC1; compressedDepth png", b"\x00" * 16, "unsupported compressed format"),
    ("theora", b"\x00" * 16, "unsupported compressed format"),
])
def test_bad_messages_are_one_value_error(fmt, data, problem):
    with pytest.raises(ValueError, match=problem):
        images.decompressed_msg(CompressedImage(header=header(), format=fmt, data=data))


def test_16_bit_png_is_refused():
    deep = (np.arange(48 * 64, dtype=np.uint16).reshape(48, 64) * 13)
    ok, data = cv2.imencode(".png", deep)
    assert ok
    with pytest.raises(ValueError, match="8-bit only"):
        images.decompressed_array(CompressedImage(header=header(), format="mono16; png compressed mono16",
                                                  data=data.tobytes()))


@settings(max_examples=25, deadline=None)
@given(h=st.integers(1, 40), w=st.integers(1, 40), grey=st.booleans(), seed=st.integers(0, 99))
def test_png_round_trip_any_size(h, w, grey, seed):
    shape = (h, w) if grey else (h, w, 3)
    picture = np.random.default_rng(seed).integers(0, 256, shape, dtype=np.uint8)
    out = images.decompressed_msg(wire(images.compressed_msg(picture, header(), "png")))
    assert (out.height, out.width) == (h, w)
    assert np.array_equal(images.image_array(wire(out)), picture)
