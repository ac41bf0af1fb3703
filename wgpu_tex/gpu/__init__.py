"""The wgpu boundary: the only package that calls wgpu.

``device`` chooses the adapter and opens the device; ``renderer`` owns the GPU state
(shader, pipeline, sampler and bind-group caches, per-object buffers, uploaded textures)
and executes compiled plans (``executor``); ``uploads`` writes textures, ``targets``
holds the offscreen and window attachments and the readback, ``surface`` configures a
window's canvas, ``timers`` the GPU timestamp queries; ``uniforms`` packs the bytes of the
WGSL uniform structs (plain numpy). Nothing here names a technique: techniques are data
(``wgpu_tex.techniques``).
"""
