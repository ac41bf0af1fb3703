"""The moderngl peer: a hand-written OpenGL 3.3 program drawing what the renderer draws.

Owns: the scene's inputs as plain data (:func:`scene_inputs`: the uniform bytes of
``wgsl/common.wgsl``'s structs, packed by the same pure functions the renderer uses, the
vertex arrays, the texture's mip chain and sampler, the override constants), the GLSL
header the programs share (the uniform blocks, the same Phong), and
:class:`ModernGLPeer`, which draws one frame into a framebuffer (4x multisampled and
resolved when ``msaa`` is 4) and reads it back as uint8 (H, W, 4), row 0 at the top.
Back faces are culled where the renderer culls them (``SceneInputs.cull_back_faces``,
from the view step), so the two still draw the same triangles.

Each technique declares its program (``Technique.gl_port``): a line-by-line port of its
default WGSL path (the same texture lookups, the same constants), so a per-frame ratio
measures the shader toolchain and the API, not two algorithms.

The std140 layout of the GLSL uniform blocks equals the WGSL uniform layout of the same
structs (mat4 and vec4 members only), so the renderer's bytes are uploaded as they are.
GL's clip depth is [-1, 1] where WebGPU's is [0, 1]: the view-projection maps the visible
depth range to [0, 1], which GL also draws (only the near clip differs; a framed object
never reaches it). Screen y runs up in GL: the derivatives' sign flips, which the
ported code only uses through squares, areas and a symmetric tap pattern.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_COMMON = """
layout(std140) uniform Frame {
    mat4 view_proj; vec4 eye; vec4 view_dir; vec4 ambient; vec4 diffuse; vec4 specular;
} frame;
layout(std140) uniform Object {
    mat4 model; mat4 normal_mat; vec4 unit_box; vec4 params[4]; vec4 lit_eye; vec4 lit_light;
} object;
layout(std140) uniform TexParams { vec4 scale; vec4 offset; } texp;
"""

_LIGHTING = """
vec3 safe_normalize(vec3 v, vec3 fallback) {
    float l2 = dot(v, v);
    return l2 > 1e-30 ? v * inversesqrt(max(l2, 1e-30)) : fallback;
}
vec3 toward_eye(vec4 eye, vec3 pos, vec3 fallback) {
    return safe_normalize(eye.xyz - pos * eye.w, fallback);
}
float specular_power(float x) {
#if SHININESS == 0
    return pow(x, frame.specular.w);
#else
    float b = x;
    float r = (SHININESS & 1) != 0 ? b : 1.0;
    for (int bit = 1; bit < 8; bit++) {
        b = b * b;
        r = r * (((SHININESS >> bit) & 1) != 0 ? b : 1.0);
    }
    return r;
#endif
}
vec3 phong(vec3 base, vec3 normal, vec3 pos) {
#if LIGHTING == 0
    return base;
#else
    vec3 v = toward_eye(object.lit_eye, pos, object.lit_light.xyz);
    vec3 n_unit = safe_normalize(normal, v);
    float ndv = dot(n_unit, v);
    vec3 n = ndv < 0.0 ? -n_unit : n_unit;
    vec3 l = object.lit_light.xyz;
    float ndl = dot(n, l);
    float rdv = 2.0 * ndl * abs(ndv) - dot(l, v);
    float spec = ndl > 0.0 ? specular_power(max(rdv, 0.0)) : 0.0;
    return base * (frame.ambient.rgb + frame.diffuse.rgb * max(ndl, 0.0)) + frame.specular.rgb * spec;
#endif
}
"""

CLEAR = (0.1, 0.1, 0.12, 1.0)


@dataclass
class SceneInputs:
    """One object's frame as plain data: what the renderer uploads and binds for it."""

    technique: str
    size: tuple                  # (width, height)
    msaa: int
    frame: bytes                 # common.wgsl Frame
    object: bytes                # common.wgsl Object
    texparams: bytes             # TexParams (scale xyz, offset xyz)
    arrays: dict                 # "position", "normal", "uv" float32; "index" uint32 (T, 3)
    levels: list                 # uint8 RGBA mip chain, level 0 first
    sampler: dict                # the texture's wgpu sampler descriptor
    constants: dict              # the pipeline's override constants
    camera: object = None        # the view step's camera in the GPU's world (scene.camera)
    light: object = None         # the scene's Light
    clear: tuple = CLEAR
    cull_back_faces: bool = False   # as the renderer draws it (ObjectView.cull_back_faces)


def scene_inputs(scene) -> SceneInputs:
    """The inputs of ``scene``'s one object (a technique with a mesh, or the torus's grid,
    built on the CPU exactly as its compute stage builds it), from the same pure functions
    the renderer's executor calls (the view step and ``gpu.uniforms``)."""
    from wgpu_tex import techniques
    from wgpu_tex.gpu import uniforms
    from wgpu_tex.scene import geometry
    from wgpu_tex.scene.view import frame_view
    from wgpu_tex.techniques import default_texture
    if len(scene.objects) != 1:
        raise ValueError("the GL peer draws scenes of one object")
    obj = scene.objects[0]
    tech = techniques.get(obj.technique)
    view = frame_view(scene)
    ov = view.objects[0]
    if tech.compute is not None:
        from wgpu_tex.techniques.torus import compute_plan
        plan = compute_plan(obj.params, None, ov.pixels_per_unit)
        g = geometry.torus_grid(*plan.radii, plan.n_psi, plan.n_phi, plan.tiles)
        arrays = {"position": g.positions, "normal": g.normals, "uv": g.uvs, "index": g.triangles}
        unit_box, box = np.array([0, 0, 0, 1], np.float32), None
    else:
        prep = geometry.prepared(obj.mesh)
        arrays = {"position": prep.positions_rel, "normal": prep.normals, "index": prep.triangles}
        unit_box = np.array([*prep.box_offset, prep.box_scale], np.float32)
        box, plan = (prep.lo, prep.hi), None
    arrays = {k: np.ascontiguousarray(v, np.uint32 if k == "index" else np.float32)
              for k, v in arrays.items()}
    tex = obj.texture or default_texture(tech.texture.default)
    scale, offset = tex.coord_transform()
    texp = np.zeros(8, np.float32)
    texp[:3], texp[4:7] = scale, offset
    constants = dict(tech.constants_for(obj.params))
    if tech.lit:
        constants["LIGHTING"] = 1 if scene.light.enabled else 0
        constants["SHININESS"] = uniforms.shininess_constant(scene.light) if scene.light.enabled else 0
    cam = view.gpu_camera
    return SceneInputs(
        obj.technique, tuple(scene.size) if not np.isscalar(scene.size) else (scene.size,) * 2,
        scene.msaa, uniforms.frame_bytes(cam, scene.light),
        uniforms.object_bytes(obj, tech, unit_box, cam, scene.light,
                              (ov.rotation, ov.offset, ov.scale), box, plan),
        texp.tobytes(), arrays, [np.ascontiguousarray(x) for x in tex.mip_levels(tex.texels())],
        tex.sampler_descriptor(), constants, cam, scene.light,
        cull_back_faces=ov.cull_back_faces)


def _defines(constants: dict) -> str:
    out = []
    for k, v in constants.items():
        if isinstance(v, float) or (isinstance(v, (int, np.integer)) and k == "LOD_BIAS"):
            out.append(f"#define {k} {float(v)!r}")
        else:
            out.append(f"#define {k} {int(v)}")
    for k in ("LIGHTING", "SHININESS"):
        if k not in constants:
            out.append(f"#define {k} 0")
    return "\n".join(out) + "\n"


def gl_port(technique: str):
    """The technique's GLSL port (``Technique.gl_port``); BadInputError where it has none."""
    from wgpu_tex import techniques
    from wgpu_tex.errors import BadInputError
    port = techniques.get(technique).gl_port
    if port is None:
        raise BadInputError(f"the moderngl peer has no GLSL port of {technique!r}")
    return port


def program_source(technique: str, constants: dict) -> tuple[str, str]:
    """(vertex, fragment) GLSL of ``technique`` with ``constants`` as #defines."""
    head = "#version 330\n" + _defines(constants) + _COMMON
    port = gl_port(technique)
    return head + port.vertex, head + _LIGHTING + port.fragment


def create_context():
    """A standalone moderngl context on EGL (headless), else the platform default."""
    import moderngl
    try:
        return moderngl.create_standalone_context(backend="egl")
    except Exception:
        return moderngl.create_standalone_context()


def _write_level_3d(tex, level: int, img: np.ndarray) -> None:
    """glTexSubImage3D of one mip level (moderngl 5's Texture3D.write has no level),
    through EGL's procedure lookup; the level GL generated stays when EGL is not there."""
    import ctypes
    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    addr = egl.eglGetProcAddress(b"glTexSubImage3D")
    if not addr:
        return
    u, i = ctypes.c_uint, ctypes.c_int
    sub = ctypes.CFUNCTYPE(None, u, i, i, i, i, i, i, i, u, u, ctypes.c_void_p)(addr)
    d, h, w = img.shape[:3]
    data = np.ascontiguousarray(img)
    tex.use(0)
    GL_TEXTURE_3D, GL_RGBA, GL_UNSIGNED_BYTE = 0x806F, 0x1908, 0x1401
    sub(GL_TEXTURE_3D, level, 0, 0, 0, w, h, d, GL_RGBA, GL_UNSIGNED_BYTE, data.ctypes.data)


class ModernGLPeer:
    """The program, built once for ``inputs``; ``frame()`` draws and reads back one image.
    Every frame runs inside ``with ctx:`` (makes the context current: another GL user in
    the process, wgpu-native's GL backend included, may have made its own current)."""

    name = "moderngl"

    def __init__(self, inputs: SceneInputs, ctx=None):
        import moderngl
        self.ctx = ctx = ctx or create_context()
        self.inputs = inp = inputs
        with ctx:
            vs, fs = program_source(inp.technique, inp.constants)
            self.prog = prog = ctx.program(vertex_shader=vs, fragment_shader=fs)
            self.ubos = []
            for binding, (block, data) in enumerate((("Frame", inp.frame), ("Object", inp.object),
                                                     ("TexParams", inp.texparams))):
                buf = ctx.buffer(data)
                if block in prog:
                    prog[block].binding = binding
                self.ubos.append((buf, binding))
            port = gl_port(inp.technique)
            names = port.attributes
            content = []
            for name in names:
                a = inp.arrays[name]
                if f"in_{name}" in prog:
                    content.append((ctx.buffer(a.tobytes()), f"{a.shape[1]}f", f"in_{name}"))
            self.ibo = ctx.buffer(inp.arrays["index"].tobytes())
            self.vao = ctx.vertex_array(prog, content, self.ibo, index_element_size=4)
            self.texture = self._texture(ctx, inp)
            sampler = port.sampler
            if sampler in prog:
                prog[sampler].value = 0
            w, h = inp.size
            self.resolved = ctx.framebuffer(color_attachments=[ctx.renderbuffer((w, h), 4)])
            if inp.msaa > 1:
                self.fbo = ctx.framebuffer(
                    color_attachments=[ctx.renderbuffer((w, h), 4, samples=inp.msaa)],
                    depth_attachment=ctx.depth_renderbuffer((w, h), samples=inp.msaa))
            else:
                self.fbo = ctx.framebuffer(color_attachments=self.resolved.color_attachments,
                                           depth_attachment=ctx.depth_renderbuffer((w, h)))
        self.mode = moderngl.TRIANGLES
        self.image = self.frame()

    @staticmethod
    def _texture(ctx, inp: SceneInputs):
        import moderngl
        levels = inp.levels
        base = levels[0]
        if base.ndim == 4:
            d, h, w = base.shape[:3]
            tex = ctx.texture3d((w, h, d), 4, base.tobytes())
        else:
            h, w = base.shape[:2]
            tex = ctx.texture((w, h), 4, base.tobytes())
        if len(levels) > 1:
            tex.build_mipmaps(0, len(levels) - 1)     # allocates the chain; overwritten below
            for i, img in enumerate(levels[1:], 1):
                if img.ndim == 4:
                    _write_level_3d(tex, i, img)
                else:
                    tex.write(img.tobytes(), level=i)
        s = inp.sampler
        linear = s.get("min_filter") == "linear"
        mip = len(levels) > 1 and s.get("mipmap_filter") == "linear"
        tex.filter = ((moderngl.LINEAR_MIPMAP_LINEAR if mip else moderngl.LINEAR) if linear
                      else moderngl.NEAREST, moderngl.LINEAR if s.get("mag_filter") == "linear"
                      else moderngl.NEAREST)
        repeat = s.get("address_mode_u") == "repeat"
        tex.repeat_x = tex.repeat_y = repeat
        if base.ndim == 4:
            tex.repeat_z = repeat
        if s.get("max_anisotropy", 1) > 1:
            tex.anisotropy = float(s["max_anisotropy"])
        return tex

    def frame(self) -> np.ndarray:
        """Draw, resolve (MSAA), read back; uint8 (H, W, 4), row 0 at the top."""
        import moderngl
        ctx = self.ctx
        with ctx:
            self.fbo.use()
            ctx.enable(moderngl.DEPTH_TEST)
            if self.inputs.cull_back_faces:     # GL's defaults: back faces, CCW in front
                ctx.enable(moderngl.CULL_FACE)
            else:
                ctx.disable(moderngl.CULL_FACE)
            self.fbo.clear(*self.inputs.clear, depth=1.0)
            for buf, binding in self.ubos:
                buf.bind_to_uniform_block(binding)
            self.texture.use(0)
            self.vao.render(self.mode)
            if self.fbo is not self.resolved:
                ctx.copy_framebuffer(self.resolved, self.fbo)
            raw = self.resolved.read(components=4)
        w, h = self.inputs.size
        self.image = np.frombuffer(raw, np.uint8).reshape(h, w, 4)[::-1]
        return self.image
