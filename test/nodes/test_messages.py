"""nodes/messages.py: fields to and from 32FC1 images and Float32MultiArray messages."""

import numpy as np
import pytest


def test_image_and_array_round_trips():
    from input_design_ros.nodes import messages as M

    field = np.arange(12.0).reshape(3, 4) / 7.0
    img = M.field_image(1_500_000_000, field)
    assert (img.encoding, img.height, img.width, img.step, len(img.data)) == ("32FC1", 3, 4, 16, 48)
    stamp, back = M.image_field(img)
    assert stamp == 1_500_000_000
    np.testing.assert_array_equal(back, field.astype(np.float32))
    # A big-endian image with padded rows, as another publisher may send it.
    padded = np.zeros((3, 6), ">f4")
    padded[:, :4] = field
    img.is_bigendian, img.step, img.data = 1, 24, padded.tobytes()
    np.testing.assert_array_equal(M.image_field(img)[1], field.astype(np.float32))
    img.encoding = "mono8"
    with pytest.raises(ValueError, match="32FC1"):
        M.image_field(img)
    np.testing.assert_array_equal(M.array_field(M.field_array(field)), field.astype(np.float32))
    arr = M.field_array(field)
    arr.layout.dim[0].size = 5
    with pytest.raises(ValueError, match="do not match"):
        M.array_field(arr)
