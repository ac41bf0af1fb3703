"""Record the C type strings wgpu-py builds structs of during one frame of every
technique and output, in first-use order, for wgpu_tex/gpu/warmup.py's FFI_TYPES.
Usage: .venv/bin/python scripts/record_ffi_types.py  (prints the tuple's lines)"""
import os

os.environ["WGPU_TEX_NO_WARMUP"] = "1"

from wgpu.backends.wgpu_native._ffi import ffi  # noqa: E402

seen = []
original = ffi.new


def recording_new(ctype, *args, **kwargs):
    if isinstance(ctype, str) and ctype not in seen:
        seen.append(ctype)
    return original(ctype, *args, **kwargs)


ffi.new = recording_new

from wgpu_tex import make_object, make_scene  # noqa: E402
from wgpu_tex.gpu.renderer import Renderer  # noqa: E402

renderer = Renderer()
for technique in ("carve", "mirror", "torus"):
    renderer.render(make_scene([make_object(technique)], size=64))
renderer.render_outputs(make_scene([make_object("carve")], size=64), ("color", "depth", "coverage"))
for name in seen:
    print(f'    "{name}",')
