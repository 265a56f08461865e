"""A static square YOLO export (OpenVINO) reshaped to the frame's own aspect.

Ultralytics exports YOLO to OpenVINO with a fixed 640x640 input: a 640x480 frame is
letterboxed with 160 rows of grey padding, a quarter of the network's work spent on nothing
(a ``.pt`` model is padded only to the next multiple of the stride). The convolutions take
any size; what pins the export to its square are a few constants written in at export time:
the head's anchor centres and strides (one per output cell), the reshapes that flatten the
cells (their count), and the attention block's reshapes at the coarsest level (its side).
:func:`reshape_square_yolo` rewrites exactly those for another input size and lets OpenVINO
infer the rest; a graph that does not hold them is left alone (a ValueError), so the caller
keeps the letterbox.

The rectangle is the one Ultralytics gives ``.pt`` models: the frame scaled so its long side
is the export's size, each side rounded up to the stride (:func:`rect_input_shape`).
"""

import math
from typing import Dict, Sequence, Tuple

import numpy as np

STRIDES = (8, 16, 32)


def rect_input_shape(height: int, width: int, size: int = 640,
                     stride: int = 32) -> Tuple[int, int]:
    """(rows, cols) of the network input for a ``height`` x ``width`` frame: the frame scaled
    so its long side is ``size``, each side rounded up to a multiple of ``stride``."""
    if height <= 0 or width <= 0:
        raise ValueError("frame size must be positive, got %dx%d" % (width, height))
    scale = float(size) / max(height, width)
    rows = int(math.ceil(round(height * scale, 6) / stride)) * stride
    cols = int(math.ceil(round(width * scale, 6) / stride)) * stride
    return min(rows, size), min(cols, size)


def anchor_grid(rows: int, cols: int,
                strides: Sequence[int] = STRIDES) -> Tuple[np.ndarray, np.ndarray]:
    """YOLO's anchor centres (1, 2, N: x then y, in cells) and strides (1, 1, N) for an input of
    ``rows`` x ``cols``: every cell of every level, row by row, finest level first."""
    points, scales = [], []
    for s in strides:
        ys, xs = np.meshgrid(np.arange(rows // s) + 0.5, np.arange(cols // s) + 0.5,
                             indexing="ij")
        points.append(np.stack([xs.ravel(), ys.ravel()]))
        scales.append(np.full(xs.size, float(s)))
    return (np.concatenate(points, axis=1)[None].astype(np.float32),
            np.concatenate(scales)[None, None].astype(np.float32))


def _reshape_target(values: Sequence[int], sides: Dict[int, Tuple[int, int]],
                    counts: Dict[int, int]) -> list:
    """A Reshape's target shape for the new input: a trailing (side, side) pair of a level
    becomes (rows, cols) of that level, a flattened cell count becomes the new count."""
    new = [int(v) for v in values]
    if len(new) == 4 and new[2] == new[3] and new[2] in sides:
        new[2], new[3] = sides[new[2]]
    return [counts.get(v, v) if i >= 2 else v for i, v in enumerate(new)]


def reshape_square_yolo(model, rows: int, cols: int, strides: Sequence[int] = STRIDES) -> int:
    """Rewrite an OpenVINO ``model`` (read, not compiled) exported for a square input to take
    ``rows`` x ``cols`` (multiples of the largest stride). Returns the number of constants
    rewritten; a ValueError (the model untouched or unusable: read it again) where the graph
    is not a square YOLO detection export with its anchors in it."""
    import openvino as ov
    from openvino import opset13

    params = model.get_parameters()
    shape = params[0].get_partial_shape() if len(params) == 1 else None
    if shape is None or shape.is_dynamic or len(shape) != 4:
        raise ValueError("not a static single-input model")
    size = int(shape[2].get_length())
    if int(shape[3].get_length()) != size:
        raise ValueError("input is not square")
    if rows % max(strides) or cols % max(strides):
        raise ValueError("input %dx%d is not a multiple of the stride %d"
                         % (cols, rows, max(strides)))
    old_count = sum((size // s) ** 2 for s in strides)
    new_count = sum((rows // s) * (cols // s) for s in strides)
    old_anchors, old_strides = anchor_grid(size, size, strides)
    new_anchors, new_strides = anchor_grid(rows, cols, strides)
    sides = {size // s: (rows // s, cols // s) for s in strides}
    counts = {(size // s) ** 2: (rows // s) * (cols // s) for s in strides}
    counts[old_count] = new_count

    replaced = {"anchors": 0, "strides": 0, "reshapes": 0}
    for op in model.get_ordered_ops():
        if op.get_type_name() != "Constant":
            continue
        dims = list(op.get_output_shape(0))
        new = None
        if dims == [1, 2, old_count] and np.array_equal(op.get_data(), old_anchors):
            new, kind = new_anchors, "anchors"
        elif dims == [1, 1, old_count] and np.array_equal(op.get_data(), old_strides):
            new, kind = new_strides, "strides"
        elif len(dims) == 1 and dims[0] <= 6 and any(
                t.get_node().get_type_name() == "Reshape"
                for t in op.output(0).get_target_inputs()):
            values = [int(v) for v in op.get_data()]
            target = _reshape_target(values, sides, counts)
            if target != values:
                new, kind = np.array(target, dtype=op.get_data().dtype), "reshapes"
        if new is not None:
            op.output(0).replace(opset13.constant(new).output(0))
            replaced[kind] += 1
    if not replaced["anchors"] or not replaced["strides"]:
        raise ValueError("no anchor constants for a %dx%d input in the graph" % (size, size))
    params[0].set_partial_shape(ov.PartialShape([int(shape[0].get_length()),
                                                 int(shape[1].get_length()), rows, cols]))
    try:
        model.validate_nodes_and_infer_types()
    except RuntimeError as exc:
        raise ValueError("the graph does not take %dx%d: %s"
                         % (cols, rows, str(exc).splitlines()[0] if str(exc) else "?"))
    outputs = [list(o.get_partial_shape().to_shape()) for o in model.outputs
               if o.get_partial_shape().is_static]
    if not any(new_count in dims for dims in outputs):
        raise ValueError("outputs %s do not hold the %d cells of the new input"
                         % (outputs, new_count))
    return sum(replaced.values())
