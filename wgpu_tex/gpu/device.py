"""Adapter and device selection: one shared device per process.

Order of preference: the adapter named by ``WGPU_TEX_ADAPTER`` when set: a
case-insensitive substring of the adapter's name (e.g. ``llvmpipe``), or ``index:N``, the
N-th adapter (from 0) of the list ``wgpu-tex info`` prints (its ``available:`` lines, in
that order), which tells two identical GPUs apart; otherwise a discrete GPU, an
integrated GPU, a virtual GPU, then a CPU adapter (Mesa lavapipe), preferring
Vulkan/Metal/D3D12 over OpenGL. No adapter at all raises :class:`GPUError` with what to
install.
"""
from __future__ import annotations

import os
import sys
import tempfile
from dataclasses import dataclass

from wgpu_tex.errors import GPUError

ADAPTER_ENV = "WGPU_TEX_ADAPTER"
INDEX_PREFIX = "index:"              # WGPU_TEX_ADAPTER=index:N, N into list_adapters()
BACKENDS_ENV = "WGPU_TEX_BACKENDS"   # "all": probe OpenGL too (default: primary backends)

_TYPE_RANK = {"DiscreteGPU": 0, "IntegratedGPU": 1, "VirtualGPU": 2, "CPU": 3}
_BACKEND_RANK = {"Vulkan": 0, "Metal": 0, "D3D12": 0, "OpenGL": 1}

# Features we use when the adapter has them.
OPTIONAL_FEATURES = ("timestamp-query", "float32-filterable")


@dataclass
class GPU:
    """The selected adapter and its device."""

    adapter: object
    device: object
    name: str
    backend: str
    adapter_type: str
    description: str
    wanted: str = ""     # the WGPU_TEX_ADAPTER it was chosen by ("": none)

    @property
    def is_lavapipe(self) -> bool:
        return "llvmpipe" in self.name.lower() or "lavapipe" in self.name.lower()

    @property
    def features(self) -> set:
        return set(self.device.features)

    def summary(self) -> str:
        return f"{self.name} ({self.adapter_type}, {self.backend}; {self.description})"


_gpu: GPU | None = None


def _quiet_mesa():
    # Mesa warns when XDG_RUNTIME_DIR is unset; give it a private folder.
    if sys.platform.startswith("linux") and not os.environ.get("XDG_RUNTIME_DIR"):
        user = os.getuid() if hasattr(os, "getuid") else os.getpid()
        d = os.path.join(tempfile.gettempdir(), f"wgpu_tex-xdg-{user}")
        os.makedirs(d, mode=0o700, exist_ok=True)
        os.environ["XDG_RUNTIME_DIR"] = d


def _rank(info) -> tuple:
    return (_TYPE_RANK.get(info.get("adapter_type", ""), 4),
            _BACKEND_RANK.get(info.get("backend_type", ""), 2))


_instance_backends: str | None = None


def _limit_backends() -> str:
    """Create wgpu's instance with the primary backends only (Vulkan, Metal, D3D12) unless
    ``WGPU_TEX_BACKENDS=all``: probing OpenGL costs start-up time and leaves an EGL
    context current, which silently breaks an OpenGL program in the same process. The
    instance is made once, so this must run before anything else asks for adapters."""
    global _instance_backends
    if _instance_backends is None:
        want = "all" if os.environ.get(BACKENDS_ENV, "").strip().lower() == "all" else "primary"
        if want == "primary":
            try:
                from wgpu.backends.wgpu_native.extras import set_instance_extras
                set_instance_extras(backends=["Primary"])
            except Exception:   # an older wgpu-py, or an instance made already
                want = "all"
        _instance_backends = want
    return _instance_backends


def list_adapters() -> list:
    _quiet_mesa()
    from wgpu_tex.gpu import warmup
    warmup.cache_parses()   # before wgpu-py's backend parses its C header
    warmup.preparse()   # wgpu-py's C types in one parse instead of ~70 (the instance's too)
    backends = _limit_backends()
    import wgpu
    try:
        adapters = list(wgpu.gpu.enumerate_adapters_sync())
    except Exception as exc:  # no driver at all, or a broken loader
        raise GPUError(f"could not enumerate GPU adapters: {exc}") from None
    if not adapters and backends == "primary":
        raise GPUError("no Vulkan, Metal or D3D12 adapter found: install a Vulkan driver (on "
                       "Debian, for the software renderer: apt-get install mesa-vulkan-drivers "
                       f"libvulkan1), or set {BACKENDS_ENV}=all to try OpenGL too")
    return adapters


def choose_adapter(adapters: list, wanted: str | None = None):
    """Pick an adapter from ``adapters`` (pure function of their info, testable)."""
    if not adapters:
        raise GPUError(
            "no GPU adapter found: install a Vulkan driver (on Debian, for the software "
            "renderer: apt-get install mesa-vulkan-drivers libvulkan1)")
    if wanted and wanted.strip().lower().startswith(INDEX_PREFIX):
        return adapters[adapter_index(wanted, adapters)]
    if wanted:
        hits = [a for a in adapters if wanted.lower() in a.info.get("device", "").lower()]
        if not hits:
            names = "; ".join(a.info.get("device", "?") + " via " + a.info.get("backend_type", "?")
                              for a in adapters)
            raise GPUError(f"{ADAPTER_ENV}={wanted!r} matches no adapter; available: {names}")
        adapters = hits
    return sorted(adapters, key=lambda a: _rank(a.info))[0]


def _describe(adapters) -> str:
    return "; ".join(f"{i}: {a.info.get('device', '?')} via {a.info.get('backend_type', '?')}"
                     for i, a in enumerate(adapters))


def adapter_index(wanted: str, adapters: list) -> int:
    """N of ``index:N`` (``wanted``), checked against ``adapters``; else a one-line
    :class:`GPUError` giving the count and the adapters by index."""
    text = wanted.strip()[len(INDEX_PREFIX):].strip()
    count = len(adapters)
    if not (text.isdigit() and len(text) <= 6):
        raise GPUError(f"{ADAPTER_ENV}={wanted!r}: index:N takes a whole number N from 0 to "
                       f"{count - 1} ({count} adapter{'s' if count != 1 else ''}: "
                       f"{_describe(adapters)})")
    n = int(text)
    if n >= count:
        raise GPUError(f"{ADAPTER_ENV}={wanted!r}: no adapter {n}, there "
                       f"{'is' if count == 1 else 'are'} {count} (numbered from 0 as "
                       f"'wgpu-tex info' lists them: {_describe(adapters)})")
    return n


def get_gpu() -> GPU:
    """The process-wide GPU (created on first use)."""
    global _gpu
    if _gpu is not None:
        return _gpu
    wanted = os.environ.get(ADAPTER_ENV) or None
    adapter = choose_adapter(list_adapters(), wanted)
    features = [f for f in OPTIONAL_FEATURES if f in adapter.features]
    try:
        device = adapter.request_device_sync(required_features=features)
    except Exception as exc:
        raise GPUError(f"could not create a device on {adapter.info.get('device')}: {exc}") from None
    info = adapter.info
    _gpu = GPU(adapter=adapter, device=device, name=info.get("device", "?"),
               backend=info.get("backend_type", "?"), adapter_type=info.get("adapter_type", "?"),
               description=info.get("description", ""), wanted=wanted or "")
    return _gpu


def versions() -> dict:
    """The versions of wgpu-py and of the wgpu-native library it loads."""
    import wgpu
    out = {"wgpu": wgpu.__version__}
    try:
        import wgpu.backends.wgpu_native as native
        out["wgpu_native"] = native.__version__
    except Exception:
        pass
    return out


def set_log_level(level: int) -> None:
    """wgpu's own log at ``level`` (a ``logging`` level; wgpu-native's messages follow
    the "wgpu" logger). wgpu installs its logger class on import, so import it first."""
    import logging
    import wgpu  # noqa: F401
    logging.getLogger("wgpu").setLevel(level)
