"""Texture data from what a Python user holds: numpy arrays (uint8, uint16, float in
[0, 1]; grey, grey + alpha, RGB, RGBA) and PIL images, as the uint8 arrays `Texture`
takes. The one place such data is checked, so a wrong shape or type is a BadInputError
naming it, never a GPU validation error."""
from __future__ import annotations

import warnings

import numpy as np

from wgpu_tex.errors import BadInputError

ACCEPTED = "uint8, uint16 or float (0..1) values"
_PIL_DIRECT = ("RGB", "RGBA", "L", "LA", "I;16", "I;16L", "I;16B", "F")


def _values_to_uint8(arr: np.ndarray, what: str) -> np.ndarray:
    if arr.dtype == np.uint8:
        return arr
    if arr.dtype == np.uint16:   # round half up, as the image readers do
        return ((arr.astype(np.uint32) * 510 + 65535) // 131070).astype(np.uint8)
    if arr.dtype.kind == "f":
        with np.errstate(all="ignore"):
            x = arr.astype(np.float64)
        if not np.isfinite(x).all():
            raise BadInputError(f"{what} has non-finite values (NaN or infinity)")
        lo, hi = float(x.min()), float(x.max())
        if lo < 0.0 or hi > 1.0:
            warnings.warn(f"{what}: float values span [{lo:.4g}, {hi:.4g}], outside [0, 1]: "
                          "clipped", stacklevel=4)
            x = np.clip(x, 0.0, 1.0)
        return np.rint(x * 255.0).astype(np.uint8)
    raise BadInputError(f"{what} has dtype {arr.dtype}; accepted: {ACCEPTED}")


def _from_pil(img) -> np.ndarray:
    if img.mode not in _PIL_DIRECT:
        alpha = "A" in img.getbands() or "transparency" in img.info
        img = img.convert("RGBA" if alpha else "RGB")
    arr = np.asarray(img)
    return arr.astype(np.uint16) if arr.dtype.kind in "iu" and arr.dtype != np.uint8 else arr


def texture_data(data, dimension: str = "2d", what: str = "texture") -> np.ndarray:
    """uint8 (H, W, 3|4) for ``dimension`` "2d" or (D, H, W, 3|4) for "3d", from an array
    or PIL image: (H, W) grey (2D only: a 3-D array is never guessed to be a volume) and
    (..., 1) grey, (..., 2) grey + alpha, (..., 3) RGB and
    (..., 4) RGBA; uint8 as is, uint16 scaled, float in [0, 1] (clipped with a warning
    outside). BadInputError naming the shape or dtype for anything else."""
    if type(data).__module__.startswith("PIL."):
        data = _from_pil(data)
    arr = np.asarray(data)
    if arr.dtype == object or arr.dtype.kind not in "uif":
        raise BadInputError(f"{what}: an array of {arr.dtype} (from {type(data).__name__}); "
                            f"accepted: {ACCEPTED}")
    need = 3 if dimension == "2d" else 4
    if arr.ndim == 2 and need == 3:
        arr = arr[..., None]                       # grey without a channel axis
    if arr.ndim != need or arr.shape[-1] not in (1, 2, 3, 4):
        form = "(H, W) or (H, W, C)" if need == 3 else "(D, H, W, C) (a grey volume: arr[..., None])"
        raise BadInputError(f"{what}: a {dimension.upper()} texture needs a {form} array with "
                            f"C in 1..4, got shape {arr.shape}")
    if 0 in arr.shape:
        raise BadInputError(f"{what} is empty: shape {arr.shape}")
    arr = _values_to_uint8(arr, what)
    if arr.shape[-1] in (1, 2):                    # grey (+ alpha) -> RGB (+ alpha)
        arr = np.concatenate([np.repeat(arr[..., :1], 3, axis=-1), arr[..., 1:]], axis=-1)
    return np.ascontiguousarray(arr)
