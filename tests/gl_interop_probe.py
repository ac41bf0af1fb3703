"""Run by tests/test_device.py: an OpenGL (moderngl, EGL) program set up, then a wgpu_tex
render, then the GL draw; prints the drawn pixel."""
import numpy as np
import moderngl
ctx = moderngl.create_standalone_context(backend="egl")
prog = ctx.program(vertex_shader="""#version 330
in vec2 p; void main() { gl_Position = vec4(p, 0.0, 1.0); }""",
                   fragment_shader="""#version 330
out vec4 c; void main() { c = vec4(1.0, 0.5, 0.25, 1.0); }""")
vbo = ctx.buffer(np.array([-1, -1, 3, -1, -1, 3], "f4").tobytes())
vao = ctx.simple_vertex_array(prog, vbo, "p")
fbo = ctx.simple_framebuffer((8, 8))
import wgpu_tex
wgpu_tex.render("carve", size=16)          # a wgpu_tex render between GL setup and drawing
fbo.use(); fbo.clear(0, 0, 0, 1); vao.render(moderngl.TRIANGLES)
px = np.frombuffer(fbo.read(), np.uint8).reshape(8, 8, 3)
print(px[4, 4].tolist())
