"""Start-up: wgpu-py's C struct types parsed in one go.

wgpu-py (0.32, cffi in ABI mode) builds every struct it hands to wgpu-native with
``ffi.new("WGPUXxx *")``; cffi parses each such type string with pycparser the first time,
and each parse re-declares every typedef the library has: about 20 ms a type on
lavapipe's machine, some 70 types before a first frame is read back, ~1.5 s in all
(callback signatures and ``ffi.cast`` strings included: the cache is keyed by the exact
string).
:func:`preparse` parses the types a frame needs in a single pycparser run (~25 ms) and
stores them in cffi's own cache, exactly as ``ffi.typeof`` would (a test compares every
type both ways). It touches cffi internals (``_parser``, ``_parsed_types``,
``_get_cached_btype``), so any surprise falls back to cffi's lazy parsing, which gives
the same types, only slower. ``WGPU_TEX_NO_WARMUP=1`` turns it off (for timing). The list
below was recorded from one frame of every technique and output, in first-use order
(``scripts/record_ffi_types.py`` records it again).

What is left of the parsing (wgpu-py's ``ffi.cdef`` of the whole header, ~110 ms on a quiet
machine, and the few types parsed before :func:`preparse` can run) :func:`cache_parses`
keeps on disk: pycparser's syntax trees, pickled under the cache folder keyed by the exact
text parsed and the cffi, pycparser and Python versions, loaded in a few ms instead of
parsed again. The folder is the user's own (``$XDG_CACHE_HOME/wgpu_tex/cparse``), so what
is unpickled there is what this package wrote; an unreadable file is parsed again and
rewritten.
"""
from __future__ import annotations

import hashlib
import os
import pickle
import sys
import threading
from pathlib import Path

# imported here, not in the writer thread: an import there could meet the main thread's
# import of the same module (Python's module lock then reports a deadlock)
from wgpu_tex.io.atomic import write_bytes

NO_WARMUP_ENV = "WGPU_TEX_NO_WARMUP"

FFI_TYPES = (
    "WGPUInstanceExtras *",
    "WGPUInstanceDescriptor *",
    "WGPUAdapter[]",
    "WGPUAdapterInfo *",
    "WGPUChainedStruct *",
    "WGPUNativeLimits *",
    "WGPULimits *",
    "char []",
    "WGPUStringView *",
    "WGPUQueueDescriptor *",
    "WGPUDeviceExtras *",
    "WGPUDeviceLostCallbackInfo *",
    "WGPUUncapturedErrorCallbackInfo *",
    "WGPUFeatureName[]",
    "WGPUDeviceDescriptor *",
    "WGPURequestDeviceCallbackInfo *",
    "WGPUBufferBindingLayout *",
    "WGPUBindGroupLayoutEntry *",
    "WGPUBindGroupLayoutEntry[]",
    "WGPUBindGroupLayoutDescriptor *",
    "WGPUTextureBindingLayout *",
    "WGPUSamplerBindingLayout *",
    "WGPUBindGroupLayout[]",
    "WGPUPipelineLayoutDescriptor *",
    "WGPUBindGroupDescriptor *",
    "WGPUCommandEncoderDescriptor *",
    "WGPUExtent3D *",
    "WGPUTextureDescriptor *",
    "WGPUOrigin3D *",
    "WGPUTexelCopyTextureInfo *",
    "WGPUTexelCopyBufferLayout *",
    "WGPUBufferDescriptor *",
    "WGPUTextureViewDescriptor *",
    "WGPUSamplerDescriptor *",
    "WGPUBindGroupEntry *",
    "WGPUBindGroupEntry[]",
    "WGPUShaderSourceWGSL *",
    "WGPUShaderModuleDescriptor *",
    "WGPUVertexAttribute *",
    "WGPUVertexAttribute[]",
    "WGPUVertexBufferLayout *",
    "WGPUVertexBufferLayout[]",
    "WGPUConstantEntry *",
    "WGPUConstantEntry[]",
    "WGPUVertexState *",
    "WGPUPrimitiveStateExtras *",
    "WGPUPrimitiveState *",
    "WGPUStencilFaceState *",
    "WGPUDepthStencilState *",
    "WGPUMultisampleState *",
    "WGPUColorTargetState *",
    "WGPUColorTargetState[]",
    "WGPUFragmentState *",
    "WGPURenderPipelineDescriptor *",
    "WGPUColor *",
    "WGPURenderPassColorAttachment *",
    "WGPURenderPassColorAttachment[]",
    "WGPURenderPassDepthStencilAttachment *",
    "WGPURenderPassDescriptor *",
    "uint32_t []",
    "WGPUTexelCopyBufferInfo *",
    "WGPUCommandBufferDescriptor *",
    "WGPUCommandBuffer[]",
    "WGPUBufferMapCallbackInfo *",
    "WGPUComputeState *",
    "WGPUComputePipelineDescriptor *",
    "WGPUComputePassDescriptor *",
    # from ffi.cast / from_buffer / callbacks (the readback's map callback)
    "uint8_t []",
    "uintptr_t",
    "uint8_t *",
    "intptr_t",
    "void(WGPUMapAsyncStatus, WGPUStringView, void *, void *)",
    # the device request's callbacks, and a cast it spells with a trailing space
    "void(WGPURequestDeviceStatus, WGPUDevice, WGPUStringView, void *, void *)",
    "void(WGPUDevice const *, WGPUDeviceLostReason, WGPUStringView, void *, void *)",
    "void(WGPUDevice const *, WGPUErrorType, WGPUStringView, void *, void *)",
    "WGPUChainedStruct * ",
)

_done = False


def preparse(types=FFI_TYPES) -> int:
    """Parse ``types`` (C type strings) into cffi's cache in one pycparser run; returns
    how many were added (0 when disabled, already done, or cffi surprised us)."""
    global _done
    if _done or os.environ.get(NO_WARMUP_ENV):
        return 0
    _done = True
    try:
        from wgpu.backends.wgpu_native._ffi import ffi
        parser = ffi._parser
        with ffi._lock:
            todo = [t for t in types if t not in ffi._parsed_types]
            if not todo:
                return 0
            ast = parser._parse("void __dummy(\n%s\n);" % ",\n".join(todo))[0]
            params = ast.ext[-1].type.args.params
            if len(params) != len(todo):
                return 0
            parsed = {}
            for name, param in zip(todo, params):
                tp = parser._get_type_and_quals(param.type)[0]
                raw = tp.is_raw_function
                if raw:
                    tp = tp.as_function_pointer()
                parsed[name] = (ffi._get_cached_btype(tp), raw)
            ffi._parsed_types.update(parsed)
        return len(parsed)
    except Exception:    # a type this wgpu-py lacks, or other cffi internals: parse lazily
        return 0


CACHE_FOLDER = "cparse"


class CachedParser:
    """pycparser's ``CParser`` with its syntax trees kept on disk by the text parsed."""

    def __init__(self, parser, folder: Path, versions: str):
        self.parser, self.folder, self.versions = parser, folder, versions
        self.hits = self.misses = 0
        self._writers: list = []

    def path_for(self, text: str) -> Path:
        key = hashlib.sha256((self.versions + "\n" + text).encode()).hexdigest()[:32]
        return self.folder / f"{key}.pickle"

    def parse(self, text: str, filename: str = "", debug: bool = False):
        path = self.path_for(text)
        try:
            ast = pickle.loads(path.read_bytes())
            self.hits += 1
            return ast
        except Exception:   # absent, unreadable or from elsewhere: parse it again
            pass
        ast = self.parser.parse(text, filename, debug)
        self.misses += 1
        # pickled and written beside the device's start-up (the header's tree takes ~0.1 s);
        # not a daemon, so the interpreter finishes the (atomic) write before it exits
        writer = threading.Thread(target=_store, args=(path, ast), name="wgpu_tex-cparse")
        writer.start()
        self._writers.append(writer)
        return ast

    def flush(self) -> None:
        """Wait for the trees still being written."""
        while self._writers:
            self._writers.pop().join()


def _store(path: Path, ast) -> None:
    try:
        write_bytes(path, pickle.dumps(ast, protocol=pickle.HIGHEST_PROTOCOL))
    except Exception:   # a read-only or full disk: the cache is an optimisation only
        pass


def cache_parses(folder: Path | None = None) -> CachedParser | None:
    """Route cffi's pycparser runs through a :class:`CachedParser` in ``folder`` (default
    the cache folder's ``cparse``); must run before wgpu-py's backend is imported to cover
    its ``cdef``. Returns the parser (None when disabled, without a cache folder, or with a
    cffi whose parser hook differs)."""
    if os.environ.get(NO_WARMUP_ENV):
        return None
    try:
        import cffi
        import cffi.cparser as cparser
        import pycparser
        if isinstance(cparser._parser_cache, CachedParser):
            return cparser._parser_cache
        if not callable(getattr(cparser, "_get_parser", None)):
            return None
        if folder is None:
            from wgpu_tex.scene.procedural import cache_dir
            base = cache_dir()
            if base is None:
                return None
            folder = base / CACHE_FOLDER
        versions = f"cffi {cffi.__version__} pycparser {pycparser.__version__} {sys.version}"
        cached = CachedParser(cparser._get_parser(), Path(folder), versions)
        cparser._parser_cache = cached
        return cached
    except Exception:
        return None
