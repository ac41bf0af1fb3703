"""What the frame-time benchmark (:mod:`wgpu_tex.harness.benchmark`) and the peers benchmark
(:mod:`wgpu_tex.harness.peers`) both need: the default model and the machine's description
in a result's ``meta``. Its own module so that neither harness imports the other for it
(``benchmark`` hands ``--peers`` to ``peers``; ``peers`` imports only this)."""
from __future__ import annotations

import os
import platform
import time
from pathlib import Path

MODEL_ENV = "WGPU_TEX_BENCH_MODEL"


def default_model() -> str | None:
    """The benchmark's default mesh: ``$WGPU_TEX_BENCH_MODEL``, else the course's bunny
    beside a source checkout (``../shared/data/models/bunny.t``), else None (the built-in
    torus knot). Looked up when a benchmark runs, not at import."""
    if os.environ.get(MODEL_ENV):
        return os.environ[MODEL_ENV]
    checkout = Path(__file__).resolve().parents[2]
    bunny = checkout.parent / "shared" / "data" / "models" / "bunny.t"
    return str(bunny) if bunny.is_file() else None


def pygfx_available() -> bool:
    try:
        import pygfx  # noqa: F401
        import rendercanvas.offscreen  # noqa: F401
        return True
    except Exception:
        return False


def meta(gpu) -> dict:
    from wgpu_tex.gpu.device import versions
    m = {"adapter": gpu.name, "backend": gpu.backend, "adapter_type": gpu.adapter_type,
         "driver": gpu.description, **versions(),
         "python": platform.python_version(), "platform": platform.platform(),
         "cpus": os.cpu_count(), "date": time.strftime("%Y-%m-%d %H:%M:%S"),
         "timestamps": "timestamp-query" in gpu.device.features}
    if pygfx_available():
        import pygfx
        m["pygfx"] = pygfx.__version__
    try:
        m["load_average"] = os.getloadavg()
    except OSError:
        pass
    return m
