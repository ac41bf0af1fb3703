"""Shared pytest fixtures: the course data folder, the GPU renderer (asserting lavapipe in
CI), and small helpers."""
import os
from pathlib import Path

import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    """The course data folder ../shared/data next to the repository; skips if missing
    (in CI it must be there, so there it fails instead)."""
    if not SHARED_DATA.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"CI: course data folder {SHARED_DATA} is missing")
        pytest.skip("../shared/data not present")
    return SHARED_DATA


@pytest.fixture(scope="session")
def gpu():
    """The selected GPU. In CI (CI set) it must be Mesa lavapipe on Vulkan: GPU tests are
    never silently skipped or run on some other adapter there."""
    from wgpu_tex.gpu.device import get_gpu
    g = get_gpu()
    if os.environ.get("CI"):
        assert g.is_lavapipe, f"CI must run on lavapipe, got {g.summary()}"
        assert g.backend == "Vulkan", f"CI must run on Vulkan, got {g.summary()}"
    return g


@pytest.fixture(scope="session")
def renderer(gpu):
    from wgpu_tex.gpu.renderer import Renderer
    return Renderer(gpu)


# -- image log: WGPU_TEX_IMAGE_LOG=path records a digest of every offscreen render -------
# (test id, index within the test, shape, dtype, sha256 of the colour pixels), so two runs of the
# suite -- before and after a refactor -- can be compared image by image.
_IMAGE_LOG = os.environ.get("WGPU_TEX_IMAGE_LOG")


@pytest.fixture(autouse=True)
def _image_log(request):
    if not _IMAGE_LOG:
        yield
        return
    import functools
    import hashlib
    import json
    from wgpu_tex.gpu.renderer import Renderer
    original = Renderer.render_outputs_submit   # render(), render_outputs(), the CLI, batch
    count = [0]

    @functools.wraps(original)
    def logged(self, *args, **kwargs):
        pending = original(self, *args, **kwargs)
        if "color" not in kwargs.get("outputs", args[1] if len(args) > 1 else ("color",)):
            return pending
        index, pick = count[0], pending._pick     # colour frames, numbered in submit order
        count[0] += 1

        def log_then_pick(got):
            img = got.get(Renderer.HOST_IMAGES["color"])
            if img is not None:
                digest = hashlib.sha256(img.tobytes()).hexdigest()
                with open(_IMAGE_LOG, "a") as f:
                    f.write(json.dumps([request.node.nodeid, index, list(img.shape),
                                        str(img.dtype), digest]) + "\n")
            return pick(got)
        pending._pick = log_then_pick
        return pending

    Renderer.render_outputs_submit = logged
    try:
        yield
    finally:
        Renderer.render_outputs_submit = original
