"""GPU-side helpers of the offscreen target: timestamp queries read back with the image."""
from __future__ import annotations

import numpy as np


class PassTimer:
    """GPU timestamps of up to two passes a frame (slot 0: the render pass, slot 1: a
    compute pass), resolved into one buffer and copied next to the readback image."""

    SLOTS = ("draw", "compute")

    def __init__(self, device):
        import wgpu
        self.query_set = device.create_query_set(type="timestamp", count=2 * len(self.SLOTS))
        self.resolved = device.create_buffer(size=256 * len(self.SLOTS),
                                             usage=wgpu.BufferUsage.QUERY_RESOLVE | wgpu.BufferUsage.COPY_SRC)
        try:  # wgpu-py 0.32 does not wrap wgpuQueueGetTimestampPeriod; ns per tick
            from wgpu.backends.wgpu_native._api import libf
            self.period_ns = float(libf.wgpuQueueGetTimestampPeriod(device.queue._internal)) or 1.0
        except Exception:
            self.period_ns = 1.0

    def writes(self, slot: int) -> dict:
        return {"query_set": self.query_set, "beginning_of_pass_write_index": 2 * slot,
                "end_of_pass_write_index": 2 * slot + 1}

    def resolve(self, enc, slot: int):
        enc.resolve_query_set(self.query_set, 2 * slot, 2, self.resolved, 256 * slot)

    def copy(self, enc, slot: int, dst, offset: int):
        enc.copy_buffer_to_buffer(self.resolved, 256 * slot, dst, offset + 16 * slot, 16)

    def read(self, raw, offset: int, slots) -> dict:
        ticks = np.frombuffer(raw, np.uint64, 2 * len(self.SLOTS), offset).astype(np.float64)
        return {self.SLOTS[s]: float(max(ticks[2 * s + 1] - ticks[2 * s], 0.0)) * self.period_ns / 1e6
                for s in slots}
