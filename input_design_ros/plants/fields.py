"""Field plants: states that are an image (rows x cols values, row-major), not a few named signals.

A plant with a ``field_shape`` attribute ``(rows, cols)`` (the linear field plant, the cylinder
wake) has ``rows * cols`` states, ``x = field.ravel()``.  Its ``plant_info`` gives the shape
instead of listing every name, and everything that needs names (the session, the pairer) calls
them :func:`field_names`.  No ROS here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

FIELD_SHAPE = "field_shape"  # the plant_info key
FIELD_ENCODING = "32FC1"  # a field on the wire: one float32 per value (sensor_msgs/Image)


def field_names(shape) -> tuple[str, ...]:
    """``f0 .. f{rows*cols-1}``: a field's values in row-major order."""
    rows, cols = (int(v) for v in shape)
    return tuple(f"f{i}" for i in range(rows * cols))


def field_shape(info: Mapping[str, Any] | None) -> tuple[int, int] | None:
    """The (rows, cols) a vehicle's plant_info reports, or None for a plant of named states."""
    shape = None if info is None else info.get(FIELD_SHAPE)
    return None if shape is None else (int(shape[0]), int(shape[1]))


def with_field_names(params: Mapping[str, Any], info: Mapping[str, Any] | None) -> dict[str, Any]:
    """``params`` with the field's state names filled in when the vehicle is a field and the
    file names no states."""
    out = dict(params)
    shape = field_shape(info)
    if shape is not None and not out.get("state_names"):
        out["state_names"] = list(field_names(shape))
    return out


def image_values(encoding: str, height: int, width: int, step: int, is_bigendian: bool, data) -> np.ndarray:
    """The field (height, width) float64 of a 32FC1 image's fields (row padding skipped);
    ValueError naming what is wrong (encoding, size).  The live path and the bag path both
    read images through this."""
    if encoding != FIELD_ENCODING:
        raise ValueError(f"field image encoding is {encoding!r}, expected {FIELD_ENCODING}")
    rows, cols, step = int(height), int(width), int(step)
    if step < 4 * cols or len(data) != rows * step:
        raise ValueError(f"field image {rows} x {cols} with step {step} has {len(data)} bytes")
    raw = np.frombuffer(data, dtype=">f4" if is_bigendian else "<f4", count=rows * step // 4)
    return raw.reshape(rows, step // 4)[:, :cols].astype(float)
