"""The start-up pre-parse of wgpu-py's C types gives exactly the types cffi's own lazy
parse gives (each compared by its C name, kind and pointed-to size), and it really runs."""
import json
import os
import subprocess
import sys

PROBE = """
import json, os, sys
from wgpu.backends.wgpu_native._ffi import ffi
from wgpu_tex.gpu import warmup
added = warmup.preparse() if sys.argv[1] == "batch" else 0
if sys.argv[1] == "lazy":
    for t in warmup.FFI_TYPES:
        ffi._typeof(t, consider_function_as_funcptr=True)
def described(t):
    ct = ffi._typeof(t, consider_function_as_funcptr=True)
    item = getattr(ct, "item", None)
    size = ffi.sizeof(item) if item is not None and item.kind in ("struct", "primitive") else None
    return [ffi.getctype(ct), ct.kind, size]
print(json.dumps({"added": added, "types": {t: described(t) for t in warmup.FFI_TYPES}}))
"""


def _run(mode):
    env = {k: v for k, v in os.environ.items() if k != "WGPU_TEX_NO_WARMUP"}
    res = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True,
                         timeout=120, env=env)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_preparsed_types_equal_the_lazily_parsed_ones():
    batch, lazy = _run("batch"), _run("lazy")
    from wgpu_tex.gpu.warmup import FFI_TYPES
    assert batch["added"] > 50 and len(batch["types"]) == len(FFI_TYPES)
    assert batch["types"] == lazy["types"]


def test_preparse_is_off_when_asked(monkeypatch):
    from wgpu_tex.gpu import warmup
    monkeypatch.setenv("WGPU_TEX_NO_WARMUP", "1")
    monkeypatch.setattr(warmup, "_done", False)
    assert warmup.preparse() == 0
