"""The render graph: typed resources, passes that read and write them, and the compiler
that culls, orders and validates them into a :class:`Plan` (``compile``); ``frame`` builds
the passes of one frame of a scene. Plain data: no wgpu calls, no technique names."""
from wgpu_tex.graph.compile import GraphError, Pass, Plan, compile_graph
from wgpu_tex.graph.resources import (Attachment, FrameUniforms, Geometry, HostImage,
                                      SampledTexture)

__all__ = ["GraphError", "Pass", "Plan", "compile_graph", "Attachment", "FrameUniforms",
           "Geometry", "HostImage", "SampledTexture"]
