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

What is left of the parsing :func:`cache_parses` keeps on disk, under the cache folder
(``cparse/`` in the per-user cache folder, ``procedural.cache_dir``), keyed by the exact text and the cffi, pycparser and
Python versions: wgpu-py's ``ffi.cdef`` of the whole header as cffi's own declarations
(the parser's dicts of model types, ~2 ms to read, where parsing the header costs ~110 ms
and walking its syntax tree ~40 ms more), the pre-parse's model types (the structs it
names found again among those declarations, cffi comparing them by identity), and
pycparser's syntax trees of any type string parsed outside it. With the cache on, the
pre-parse runs inside wgpu-py's import, as soon as its ``ffi.dlopen`` has loaded the
library (a hook on ``cffi.FFI.dlopen`` that acts only for the header declared here), so
that the types the import itself uses come from it too.
Each file is a :mod:`wgpu_tex.io.cache` entry: keyed by its name (the hash above), its
payload a pickle (cffi's model types are a graph compared by identity, which only pickle
rebuilds in the few ms a warm start allows), signed with an HMAC under the user's own
secret in that folder. Nothing is unpickled unless the HMAC proves this user's process
wrote it for that key, and then only with an unpickler that resolves the classes of
``cffi.model`` and pycparser's syntax trees alone (:data:`MODEL_MODULES`,
:data:`TREE_MODULES`); a file that fails a check (planted, truncated, damaged, a FIFO, in
a folder other users can write) is a miss: parsed again and, where the folder is safe,
rewritten.
"""
from __future__ import annotations

import hashlib
import io
import os
import pickle
import sys
import threading
import weakref
from pathlib import Path

# imported here, not in the writer thread: an import there could meet the main thread's
# import of the same module (Python's module lock then reports a deadlock)
from wgpu_tex.io import cache as _cache

NO_WARMUP_ENV = "WGPU_TEX_NO_WARMUP"

FFI_TYPES = (
    # used by wgpu-py's own import, right after it loads the library (cache_parses'
    # hook pre-parses there)
    "void(WGPULogLevel, WGPUStringView, void *)",
    "WGPUStringView *",
    "WGPUInstanceExtras *",
    "WGPUInstanceDescriptor *",
    "WGPUAdapter[]",
    "WGPUAdapterInfo *",
    "WGPUChainedStruct *",
    "WGPUNativeLimits *",
    "WGPULimits *",
    "char []",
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
_added = 0


def preparse(types=FFI_TYPES, ffi=None) -> int:
    """Parse ``types`` (C type strings) into cffi's cache of ``ffi`` (default wgpu-py's)
    in one pycparser run; returns how many were added (0 when disabled, already done, or
    cffi surprised us)."""
    global _done, _added
    if _done or os.environ.get(NO_WARMUP_ENV):
        return 0
    try:
        if ffi is None:    # its import may pre-parse already (cache_parses' hook)
            from wgpu.backends.wgpu_native._ffi import ffi
    except Exception:
        return 0
    if _done:
        return 0
    _done = True
    try:
        with ffi._lock:
            todo = [t for t in types if t not in ffi._parsed_types]
            if not todo:
                return 0
            models = _model_types(ffi, todo)
            if models is None:
                return 0
            parsed = {name: (ffi._get_cached_btype(tp), raw) for name, (tp, raw) in zip(todo, models)}
            ffi._parsed_types.update(parsed)
        _added = len(parsed)
        return _added
    except Exception:    # a type this wgpu-py lacks, or other cffi internals: parse lazily
        return 0


def preparsed() -> int:
    """How many types :func:`preparse` added in this process (wherever it ran)."""
    return _added


def _model_types(ffi, todo) -> list | None:
    """cffi's model type and raw-function flag of each C type string in ``todo``, from one
    pycparser run, or from the parse cache's file for these strings and this header."""
    from cffi import cparser
    cache = cparser._parser_cache if isinstance(cparser._parser_cache, CachedParser) else None
    parser = ffi._parser
    path = cache.path_for(*ffi._cdefsources, *todo, suffix="types") if cache else None
    models = cache.load(path, lambda blob: _unpickle_models(blob, parser)) if cache else None
    if isinstance(models, list) and len(models) == len(todo):
        return models
    if cache:
        cache.keep = False       # the tree is not kept: the types it gives are
    try:
        params = parser._parse("void __dummy(\n%s\n);" % ",\n".join(todo))[0].ext[-1].type.args.params
    finally:
        if cache:
            cache.keep = True
    if len(params) != len(todo):
        return None
    models = []
    for param in params:
        tp = parser._get_type_and_quals(param.type)[0]
        raw = tp.is_raw_function
        models.append((tp.as_function_pointer() if raw else tp, raw))
    if cache:
        cache.store_later(path, models, lambda value: _pickle_models(value, parser))
    return models


# cffi compares structs, unions and enums by identity: a pickle of model types names those
# the header declared, and unpickling finds the parser's own objects by these names
def _pickle_models(value, parser) -> bytes:
    from cffi import model
    named = {id(tp): name for name, (tp, _) in parser._declarations.items()
             if isinstance(tp, model.BaseTypeByIdentity)}
    out = io.BytesIO()
    pickler = pickle.Pickler(out, protocol=pickle.HIGHEST_PROTOCOL)
    pickler.persistent_id = lambda obj: named.get(id(obj))
    pickler.dump(value)
    return out.getvalue()


def _unpickle_models(blob: bytes, parser):
    return _cache.restricted_loads(blob, MODEL_MODULES,
                                   persistent_load=lambda name: parser._declarations[name][0])


CACHE_FOLDER = "cparse"
# the only modules whose classes a cache file may name (any other global is refused)
MODEL_MODULES = ("cffi.model",)
TREE_MODULES = ("pycparser.c_ast", "pycparser.c_parser", "pycparser.plyparser")
MAX_ENTRY = 64 << 20     # bytes: a cache file larger than this is not read


def _load_tree(blob: bytes):
    return _cache.restricted_loads(blob, TREE_MODULES)


def _load_state(blob: bytes):
    return _cache.restricted_loads(blob, MODEL_MODULES)


class _DiskCache:
    """Pickles kept under ``folder`` (its folders up to ``root`` checked too) as keyed
    :mod:`wgpu_tex.io.cache` entries, named by a hash of the versions and what was
    parsed; misses written atomically on a writer thread."""

    def __init__(self, folder: Path, versions: str, root: Path | None = None):
        self.folder, self.versions, self.root = folder, versions, root
        self.hits = self.misses = 0
        self._writers: list = []

    def path_for(self, *parts, suffix: str = "pickle") -> Path:
        key = hashlib.sha256("\n".join([self.versions, *map(str, parts)]).encode())
        return self.folder / f"{key.hexdigest()[:32]}.{suffix}"

    def load(self, path: Path, loads=_load_tree):
        """The pickle at ``path``, or None when it is absent, unreadable, unsafe or from
        elsewhere (its HMAC is checked before ``loads`` sees a byte)."""
        blob = _cache.read(path, path.name, MAX_ENTRY, keyed=True, root=self.root)
        if blob is None:
            return None
        try:
            found = loads(blob)
        except Exception:
            return None
        self.hits += 1
        return found

    def store_later(self, path: Path, value, dumps=None) -> None:
        """Count a miss and write ``value`` beside the device's start-up, pickled by the
        writer or, given ``dumps``, now (a value that changes after); not a daemon thread,
        so the interpreter finishes the (atomic) write before it exits."""
        self.misses += 1
        value = value if dumps is None else dumps(value)
        writer = threading.Thread(target=_store, args=(path, value, self.root),
                                  name="wgpu_tex-cparse")
        writer.start()
        self._writers.append(writer)

    def flush(self) -> None:
        """Wait for the files still being written."""
        while self._writers:
            self._writers.pop().join()


def _store(path: Path, value, root: Path | None = None) -> None:
    try:
        _cache.write(path, path.name, value if isinstance(value, bytes) else
                     pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL),
                     keyed=True, root=root)
    except Exception:   # a read-only or full disk: the cache is an optimisation only
        pass


class CachedParser(_DiskCache):
    """pycparser's ``CParser`` with its syntax trees kept on disk by the text parsed."""

    def __init__(self, parser, folder: Path, versions: str, root: Path | None = None):
        super().__init__(folder, versions, root)
        self.parser = parser
        self.declarations: CachedDeclarations | None = None   # set by cache_parses
        self.keep = True     # False: parse without the cache (a header being declared)

    def parse(self, text: str, filename: str = "", debug: bool = False):
        if not self.keep:
            return self.parser.parse(text, filename, debug)
        path = self.path_for(text)
        ast = self.load(path)
        if ast is None:
            ast = self.parser.parse(text, filename, debug)
            self.store_later(path, ast)
        return ast


# what cffi's Parser._internal_parse changes on the parser (cffi 1.15-1.17)
PARSER_STATE = ("_declarations", "_included_declarations", "_anonymous_counter",
                "_int_constants", "_recomplete", "_uses_new_feature")
WHOLE_HEADER = 8192    # characters: a cdef this long is a header, not a type string


class CachedDeclarations(_DiskCache):
    """cffi's declarations of a whole header, kept on disk by the text declared.

    Walking the header's syntax tree into cffi's type model (``Parser._internal_parse``)
    costs as much again as unpickling the tree; its result, the parser's few dicts of
    model types, unpickles in ~2 ms. Only a cdef into a parser that has declared nothing
    yet is kept, so the result depends on the text, its options and the versions alone."""

    def __init__(self, internal_parse, trees: CachedParser):
        super().__init__(trees.folder, trees.versions, trees.root)
        self.internal_parse, self.trees = internal_parse, trees
        self.headers = weakref.WeakSet()   # the parsers that declared a header here

    def __call__(self, parser, csource: str) -> None:
        fresh = not (parser._declarations or parser._int_constants or parser._included_declarations)
        if len(csource) < WHOLE_HEADER or not fresh:
            self.internal_parse(parser, csource)
            return
        self.headers.add(parser)
        path = self.path_for(sorted(parser._options.items()), csource, suffix="declarations")
        state = self.load(path, _load_state)
        if isinstance(state, dict) and sorted(state) == sorted(PARSER_STATE):
            for name in PARSER_STATE:
                setattr(parser, name, state[name])
            return
        # the header's tree is not kept: its declarations are (once read, a few ms)
        self.trees.keep = False
        try:
            self.internal_parse(parser, csource)
        finally:
            self.trees.keep = True
        self.store_later(path, {name: getattr(parser, name) for name in PARSER_STATE},
                         lambda state: pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))


def _preparse_on_dlopen(declarations: CachedDeclarations) -> None:
    """Pre-parse as soon as a header declared through ``declarations`` has its library
    loaded (wgpu-py's import: ``ffi.cdef`` then ``ffi.dlopen``), so that even the types
    wgpu-py's import itself uses come from the one pre-parse. Another FFI's ``dlopen``
    is left as it is."""
    import cffi
    dlopen = cffi.FFI.dlopen

    def dlopen_then_preparse(ffi, *args, **kwargs):
        lib = dlopen(ffi, *args, **kwargs)
        if ffi._parser in declarations.headers:
            preparse(ffi=ffi)
        return lib
    cffi.FFI.dlopen = dlopen_then_preparse


def cache_parses(folder: Path | None = None) -> CachedParser | None:
    """Route cffi's pycparser runs through a :class:`CachedParser` in ``folder`` (default
    the cache folder's ``cparse``) and its header declarations through a
    :class:`CachedDeclarations`; must run before wgpu-py's backend is imported to cover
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
        root = None
        if folder is None:
            from wgpu_tex.scene.procedural import cache_dir
            root = cache_dir()
            if root is None:
                return None
            folder = root / CACHE_FOLDER
        versions = f"cffi {cffi.__version__} pycparser {pycparser.__version__} {sys.version}"
        cached = CachedParser(cparser._get_parser(), Path(folder), versions, root)
        cparser._parser_cache = cached
        internal = cparser.Parser._internal_parse
        if all(hasattr(cparser.Parser(), name) for name in PARSER_STATE):
            declarations = CachedDeclarations(internal, cached)
            # a plain function on the class, so that parser._internal_parse(text) binds it
            cparser.Parser._internal_parse = lambda parser, text: declarations(parser, text)
            cached.declarations = declarations
            _preparse_on_dlopen(declarations)
        return cached
    except Exception:
        return None
