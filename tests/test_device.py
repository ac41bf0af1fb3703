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
