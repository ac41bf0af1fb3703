"""The start-up pre-parse of wgpu-py's C types gives exactly the types cffi's own lazy
parse gives (each compared by its C name, kind and pointed-to size), and it really runs;
the on-disk parse caches give the same types and declarations as no cache."""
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
warmup.preparse()              # as the device does: this imports wgpu-py's backend
from wgpu.backends.wgpu_native._ffi import ffi
added = warmup.preparsed()     # in wgpu-py's import already, with the cache's hook
early = {t: t in ffi._parsed_types for t in warmup.FFI_TYPES[:2]}
def described(t):
    ct = ffi._typeof(t, consider_function_as_funcptr=True)
    item = getattr(ct, "item", None)
    size = ffi.sizeof(item) if item is not None and item.kind in ("struct", "primitive") else None
    return [ffi.getctype(ct), ct.kind, size]
decl = cached.declarations if cached else None
declared = {name: [tp._get_c_name() if hasattr(tp, "_get_c_name") else repr(tp), quals]
            for name, (tp, quals) in ffi._parser._declarations.items()}
print(json.dumps({"added": added, "early": early, "hits": cached.hits if cached else None, "misses": cached.misses if cached else None,
                  "declared": [decl.hits, decl.misses] if decl else None,
                  "declarations": declared, "constants": ffi._parser._int_constants,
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
    from wgpu_tex.gpu.warmup import FFI_TYPES
    folder = tmp_path / "wgpu_tex" / "cparse"
    first = _probe(tmp_path)
    trees, declared = sorted(folder.glob("*.pickle")), sorted(folder.glob("*.declarations"))
    # the pre-parse's types (and the trees of type strings parsed before it); the header's
    # declarations; neither the header's tree (~600 kB) nor the pre-parse's (~100 kB)
    assert first["misses"] >= 1 and first["hits"] == 0 and first["declared"] == [0, 1]
    assert len(trees) + 1 == first["misses"] and len(declared) == len(list(folder.glob("*.types"))) == 1
    assert max([p.stat().st_size for p in trees], default=0) < 90_000
    second = _probe(tmp_path)
    assert second["declared"] == [1, 0]
    assert second["hits"] >= 1 and second["misses"] == 0
    declared[0].write_bytes(b"\x80\x05 damaged")      # declared again, and rewritten
    third = _probe(tmp_path)
    assert third["declared"] == [0, 1] and third["misses"] == 0
    assert _probe(tmp_path)["declared"] == [1, 0]
    plain = _probe(tmp_path, WGPU_TEX_NO_WARMUP="1")          # no cache, no preparse
    assert plain["hits"] is None and plain["declared"] is None
    assert len(plain["declarations"]) > 500 and len(plain["constants"]) > 100
    # the pre-parse really ran, from the cache too (not left to cffi's lazy parse)
    assert min(first["added"], second["added"], third["added"]) >= len(FFI_TYPES) - 3
    # wgpu-py's import itself used the pre-parsed types: no string was parsed before
    assert first["added"] == second["added"] == len(FFI_TYPES)
    assert all(first["early"].values()) and all(second["early"].values())
    for key in ("types", "declarations", "constants"):
        assert first[key] == second[key] == third[key] == plain[key], key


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
