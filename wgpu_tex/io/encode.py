"""In-memory images for display: any image-like value as uint8, and PNG bytes of it (what
a notebook shows inline). The API's results and ``display`` both use it."""
from __future__ import annotations

import io
from typing import Any, Mapping

import numpy as np

from wgpu_tex.errors import BadInputError


def as_uint8_image(img: Any) -> np.ndarray:
    """``img`` (an array: grey (H, W), RGB or RGBA; uint8, uint16, or floats in [0, 1],
    clipped; or a result of ``render(outputs=...)``, whose colour is taken) as uint8."""
    if isinstance(img, Mapping):
        if "color" not in img:
            raise BadInputError(f"show: this result has no colour output ({', '.join(img)})")
        img = img["color"]
    arr = np.asarray(img)
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (1, 3, 4)):
        raise BadInputError(f"show: expected an (H, W), (H, W, 3) or (H, W, 4) image, got "
                            f"shape {arr.shape}")
    if arr.dtype == np.uint8:
        return arr
    if arr.dtype == np.uint16:
        return (arr >> 8).astype(np.uint8)
    if arr.dtype.kind in "fb":
        with np.errstate(invalid="ignore"):
            return np.round(np.clip(np.nan_to_num(arr.astype(np.float64)), 0.0, 1.0)
                            * 255).astype(np.uint8)
    raise BadInputError(f"show: unsupported image dtype {arr.dtype}")


def png_bytes(img: Any) -> bytes:
    """``img`` (see :func:`as_uint8_image`) encoded as PNG, row 0 at the top."""
    from PIL import Image
    arr = as_uint8_image(img)
    buf = io.BytesIO()
    Image.fromarray(arr[..., 0] if arr.ndim == 3 and arr.shape[2] == 1 else arr).save(buf, "PNG")
    return buf.getvalue()
