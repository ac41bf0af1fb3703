"""Adapter selection (pure, with fake adapters) and the adapter actually used."""
import os

import pytest

from wgpu_tex.gpu.device import choose_adapter
from wgpu_tex.errors import GPUError


class Fake:
    def __init__(self, device, adapter_type, backend):
        self.info = {"device": device, "adapter_type": adapter_type, "backend_type": backend}


def test_prefers_native_gpu_then_vulkan_over_gl():
    lp_gl = Fake("llvmpipe", "CPU", "OpenGL")
    lp_vk = Fake("llvmpipe (LLVM 15)", "CPU", "Vulkan")
    nv = Fake("NVIDIA H100", "DiscreteGPU", "Vulkan")
    assert choose_adapter([lp_gl, lp_vk]) is lp_vk
    assert choose_adapter([lp_gl, lp_vk, nv]) is nv


def test_name_override_and_errors():
    lp = Fake("llvmpipe (LLVM 15)", "CPU", "Vulkan")
    nv = Fake("NVIDIA H100", "DiscreteGPU", "Vulkan")
    assert choose_adapter([lp, nv], "LLVMPIPE") is lp
    with pytest.raises(GPUError, match="matches no adapter; available: NVIDIA H100"):
        choose_adapter([nv], "radeon")
    with pytest.raises(GPUError, match="mesa-vulkan-drivers"):
        choose_adapter([])


@pytest.mark.gpu
def test_selected_adapter(gpu):
    assert gpu.device is not None
    if os.environ.get("CI"):
        assert gpu.is_lavapipe and gpu.backend == "Vulkan"


PROBE = """
import json, os, sys
from wgpu_tex.gpu import device
gpu = device.get_gpu()
print(json.dumps(sorted({a.info.get("backend_type") for a in device.list_adapters()})))
"""


@pytest.mark.gpu
def test_only_the_primary_backends_are_probed_unless_asked():
    import json
    import subprocess
    import sys
    env = {k: v for k, v in os.environ.items() if k != "WGPU_TEX_BACKENDS"}
    res = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         timeout=120, env=env)
    assert res.returncode == 0, res.stderr
    backends = set(json.loads(res.stdout.strip().splitlines()[-1]))
    assert backends and backends <= {"Vulkan", "Metal", "D3D12"}, backends
    res = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         timeout=120, env={**env, "WGPU_TEX_BACKENDS": "all"})
    assert res.returncode == 0, res.stderr
    assert backends <= set(json.loads(res.stdout.strip().splitlines()[-1]))


@pytest.mark.gpu
def test_an_opengl_program_in_the_same_process_still_draws_after_a_render():
    """wgpu_tex probes no OpenGL backend, so it leaves no EGL context current: a moderngl
    program set up before a render draws its colour after it (with WGPU_TEX_BACKENDS=all,
    the old probing, the same program reads back black on Mesa)."""
    import json
    import subprocess
    import sys
    from pathlib import Path
    from helpers import need_module
    need_module("moderngl")
    probe = Path(__file__).with_name("gl_interop_probe.py")
    env = {k: v for k, v in os.environ.items() if k != "WGPU_TEX_BACKENDS"}
    res = subprocess.run([sys.executable, str(probe)], capture_output=True, text=True,
                         timeout=120, env=env)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout.strip().splitlines()[-1]) == [255, 128, 64]
