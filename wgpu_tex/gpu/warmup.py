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
"""
from __future__ import annotations

import os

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
    # the device request's cast (the cache is keyed by the exact string) and callbacks:
    # 20-50 ms each when parsed alone
    "WGPUChainedStruct * ",
    "void(WGPUDevice const *, WGPUDeviceLostReason, WGPUStringView, void *, void *)",
    "void(WGPUDevice const *, WGPUErrorType, WGPUStringView, void *, void *)",
    "void(WGPURequestDeviceStatus, WGPUDevice, WGPUStringView, void *, void *)",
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
