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


CACHED_PROBE = """
import json, sys
from wgpu_tex.gpu import warmup
cached = warmup.cache_parses()
from wgpu.backends.wgpu_native._ffi import ffi
warmup.preparse()
def described(t):
    ct = ffi._typeof(t, consider_function_as_funcptr=True)
    item = getattr(ct, "item", None)
    size = ffi.sizeof(item) if item is not None and item.kind in ("struct", "primitive") else None
    return [ffi.getctype(ct), ct.kind, size]
print(json.dumps({"hits": cached.hits if cached else None, "misses": cached.misses if cached else None,
                  "types": {t: described(t) for t in warmup.FFI_TYPES}}))
"""


def _probe(cache_home, **env_extra):
    env = {k: v for k, v in os.environ.items() if k != "WGPU_TEX_NO_WARMUP"}
    env.update(XDG_CACHE_HOME=str(cache_home), **env_extra)
    res = subprocess.run([sys.executable, "-c", CACHED_PROBE], capture_output=True, text=True,
                         timeout=120, env=env)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_parse_cache_is_filled_then_reused_and_gives_the_same_types(tmp_path):
    first = _probe(tmp_path)
    files = sorted((tmp_path / "wgpu_tex" / "cparse").glob("*.pickle"))
    assert first["misses"] >= 2 and first["hits"] == 0       # the header and the preparse
    assert len(files) == first["misses"]
    second = _probe(tmp_path)
    assert second["hits"] == first["misses"] and second["misses"] == 0
    plain = _probe(tmp_path, WGPU_TEX_NO_WARMUP="1")          # no cache, no preparse
    assert plain["hits"] is None
    assert first["types"] == second["types"] == plain["types"]


def test_parse_cache_parses_again_what_it_cannot_read(tmp_path):
    import pycparser
    from wgpu_tex.gpu.warmup import CachedParser
    parser = CachedParser(pycparser.CParser(), tmp_path, "v1")
    text = "typedef int t;\nstruct s { t a; double b[3]; };\n"
    ast = parser.parse(text)
    parser.flush()
    path = parser.path_for(text)
    assert path.exists() and (parser.hits, parser.misses) == (0, 1)
    again = parser.parse(text)
    assert (parser.hits, parser.misses) == (1, 1)
    assert again.ext[1].type.decls[1].type.dim.value == ast.ext[1].type.decls[1].type.dim.value == "3"
    path.write_bytes(b"\x80\x05 not a pickle")                  # damaged: parsed and rewritten
    assert parser.parse(text).ext[0].name == "t" and parser.misses == 2
    parser.flush()
    assert parser.parse(text).ext[0].name == "t" and parser.hits == 2
    # another text, or other versions of cffi / pycparser / Python, use another file
    other = CachedParser(pycparser.CParser(), tmp_path, "v2")
    assert other.path_for(text) != path and parser.path_for(text + " ") != path
