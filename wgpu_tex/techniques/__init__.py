"""Techniques as plain data: everything the engine needs to draw with one.

A :class:`Technique` declares its WGSL file and entry points, the vertex attributes its
vertex stage takes (in location order), the texture it samples (:class:`TextureSlot`:
dimension, and its built-in default with the function that makes it), whether Phong
lighting applies and in which space, its override constants (chosen or computed), how its
parameters are validated and packed into ``Object.params`` (up to 16 floats), a check of
the mesh it is given, the built-in model it draws when given none, and, for generated
geometry, a :class:`ComputeStage` (shader, storage outputs, and the hook
that sizes the dispatch from the parameters, the device limits and the view).

The layers above the engine read the rest of the declaration: the options it takes
(:class:`Option`: keyword, command-line flag, type, choices, help), its texture slot's
flag, its label and keys in the viewer, its ground-truth hooks (``truth_shape``,
``truth_shade``: :mod:`wgpu_tex.truth.reference` calls them), what its error budget
may be verified on (``budget_models``, ``budget_options``) and whether the frame-time
benchmark times it (``benchmark``, with ``bench_options`` and ``bench_geometry`` for
generated geometry), and its port for the moderngl peer (:class:`GLPort`). The command line, the batch
columns, the viewer's menu, ``display.view``, ``--verify``/``--max-error`` and the truth
renderer are generated from the registry.

The engine (``wgpu_tex.graph``, ``wgpu_tex.gpu``) reads only these fields and never names
a technique: adding one means one module here (or anywhere: :func:`register`, or a
package's ``wgpu_tex.techniques`` entry point) and one WGSL file. Nothing here calls wgpu.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Callable

from wgpu_tex.errors import BadInputError

# The LOD_BIAS override's choices (mip levels added to the footprint's; see the shaders)
LOD_BIASES = {b: b for b in (0.0, -0.25, -0.5, -0.75, -1.0, -1.25, -1.5)}
TAP_CHOICES = {n: n for n in range(0, 5)}   # 0: one hardware tap; n: n along the footprint

# Vertex attributes a technique may take: WGSL vertex format and bytes per vertex.
ATTRIBUTE_FORMATS = {"position": ("float32x3", 12), "normal": ("float32x3", 12),
                     "uv": ("float32x2", 8), "color": ("float32x4", 16)}


ENTRY_POINT_GROUP = "wgpu_tex.techniques"


@dataclass(frozen=True)
class Option:
    """One option a technique takes: ``name`` is its :func:`wgpu_tex.make_object` keyword,
    ``flag`` its command-line flag (default ``--name`` with dashes; None: the API only);
    ``type``, ``choices``, ``nargs``, ``metavar``, ``action`` as argparse takes them;
    ``help`` says what it does (without the technique's name: the command line adds it);
    ``path``: its value names a file (a batch manifest's cell is relative to the
    manifest's folder)."""

    name: str
    help: str
    flag: str | None = ""
    type: Callable | None = None
    choices: Any = None
    nargs: Any = None
    metavar: Any = None
    action: str | None = None
    path: bool = False

    @property
    def cli_flag(self) -> str | None:
        if self.flag is None:
            return None
        return self.flag or "--" + self.name.replace("_", "-")

    @property
    def dest(self) -> str | None:
        flag = self.cli_flag
        return flag[2:].replace("-", "_") if flag else None


@dataclass(frozen=True)
class TextureSlot:
    """The texture a technique samples (group 1: TexParams, the texture, its sampler).
    ``default`` names the built-in texture used when an object brings none, and
    ``make_default`` builds it (once per process). ``procedural`` names the textures an
    object may ask for by name (``make_object(..., texture=NAME)`` or the ``option``
    keyword), each ``make(size, seed)`` (size None: its default); ``sized_default``: the
    procedural one made when a size is given without a texture. ``flag`` is the
    command-line flag that gives the texture (a file, or a procedural name), ``help``
    what it takes."""

    dimension: str                      # "2d" or "3d"
    default: str
    make_default: Callable[[], object]
    procedural: dict = field(default_factory=dict, compare=False, hash=False)
    option: str | None = None
    flag: str = "--texture"
    help: str = ""
    metavar: str | None = None
    sized_default: str | None = None

    @property
    def dest(self) -> str:
        return self.flag[2:].replace("-", "_")


@dataclass(frozen=True)
class ComputeStage:
    """A compute shader that writes an object's geometry into fresh buffers.

    Bindings of group 0: 0 the uniform ``plan(...).uniform``, then one storage buffer per
    name in ``outputs``, in order (vertex attributes by name, and "index"). ``plan(params,
    limits, pixels_per_unit)`` validates the parameters against the device limits and
    returns the dispatch: an object with ``key`` (changes iff the geometry does),
    ``uniform`` (numpy array), ``workgroups`` (x, y, z), ``buffer_bytes`` ({output: bytes})
    and ``index_count``. ``pixels_per_unit`` is the view's (screen pixels per object
    unit), or None without a view. ``bounding_radius(params)`` frames the object.
    ``closed(params)``: whether the surface made is closed and wound counter-clockwise
    seen from outside, so that from outside no back face ever shows (None: not known)."""

    shader: str
    outputs: tuple
    plan: Callable
    bounding_radius: Callable[[dict], float]
    workgroup_size: int = 64
    entry_point: str = "cs_main"
    closed: Callable[[dict], bool] | None = None


@dataclass(frozen=True)
class GLPort:
    """A hand-written OpenGL 3.3 port of the technique's default WGSL path, drawn by the
    moderngl peer (:mod:`wgpu_tex.harness.gl_peer`): the ``vertex`` and ``fragment``
    GLSL that follows the peer's shared header (its #defines and uniform blocks; the
    fragment's after its Phong), the ``sampler`` uniform's name and the vertex
    ``attributes`` it takes (``in_NAME``), in order."""

    vertex: str
    fragment: str
    sampler: str
    attributes: tuple[str, ...]


@dataclass(frozen=True)
class Technique:
    name: str
    shader: str                     # file in wgsl/ (common.wgsl is prepended)
    attributes: tuple[str, ...]     # vertex buffers, in location order (ATTRIBUTE_FORMATS)
    texture: TextureSlot
    lit: bool = True
    compute: ComputeStage | None = None
    default_model: str | None = None  # built-in model for a technique that draws meshes
    summary: str = ""
    # Pipeline override constants chosen by object parameters:
    # (parameter, WGSL override name, {choice: value}, default choice)
    overrides: tuple = ()
    # Where Phong is evaluated (lit techniques): "object" (the uploaded positions) or
    # "unit_box" (the object's bounding box mapped uniformly to [0, 1]: p * w + xyz of
    # Object.unit_box); the renderer puts the eye and the light there (common.wgsl).
    lighting_space: str = "object"
    # (vertex, fragment) entry points for an object's params; None: vs_main, fs_main
    entry_points: Callable[[dict], tuple[str, str]] | None = None
    # (vertex, fragment) entry points of this technique's shader drawing the aux outputs
    # (depth, normals) for an object's params, in aux.wgsl's output layout and binding no
    # group 1; None (or returning None): the engine's aux shader
    aux_entry_points: Callable[[dict], tuple[str, str] | None] | None = None
    # (vertex, fragment) entry points of this technique's shader drawing the object-id
    # output for an object's params (where its draw discards fragments): the vertex stage
    # takes aux.wgsl's attributes (position, normal), the fragment binds no group 1 and
    # returns vec4u(OBJECT_ID, 0, 0, 0), an override the renderer sets to the object's id;
    # None (or returning None): the engine's ids shader
    ids_entry_points: Callable[[dict], tuple[str, str] | None] | None = None
    # Object.params (up to 16 floats, zero-padded) for an object's params; None: zeros.
    # With box_params it is called as shader_params(params, box): box is the object's
    # model-unit bounding box (lo, hi) as uploaded, or None for generated geometry. With
    # plan_params it is called as shader_params(params, plan): plan is what the compute
    # stage's ``plan`` returned for the geometry drawn, or None where that is unknown.
    shader_params: Callable[[dict], tuple] | None = None
    box_params: bool = False
    plan_params: bool = False
    # Override constants computed from the params (beside ``overrides``' choices); None: none
    constants: Callable[[dict], dict] | None = None
    # Called by make_object with (params, mesh) to check or warn about the pair; None: none
    check_mesh: Callable[[dict, object], None] | None = None
    # The options this technique takes besides its overrides' (make_object keywords)
    options: tuple[str, ...] = ()
    # options -> validated params, given the object's texture (None: the default);
    # None: the options as given, checked against the overrides
    make_params: Callable[[dict, object], dict] | None = None
    # Whether an object's params make the shader show back faces on purpose (a carve cut
    # shades them as its cap); None: never. Closed surfaces are otherwise drawn with their
    # back faces culled (wgpu_tex.scene.view: ObjectView.cull_back_faces)
    shows_back_faces: Callable[[dict], bool] | None = None
    # -- what the layers above the engine read --
    # the command line's options (and the keywords make_object documents), in help order
    cli_options: tuple = ()
    # the viewer: its menu label and the keys that switch to it (digits first)
    label: str = ""
    keys: tuple = ()
    # the demo's rotation of the built-in model, degrees
    demo_rotation: tuple = (20.0, -30.0, 0.0)
    # the course folder's files this technique reads: {"model" | "texture": file name}
    course_files: dict = field(default_factory=dict, compare=False, hash=False)
    # notes on the given options (the command line prints them as warnings):
    # option_notes(given options, texture argument) -> list of lines
    option_notes: Callable[[dict, object], list] | None = None
    # whether the technique draws the material a model file carries (uv); the others
    # say so in a line when they are given such a model
    draws_model_material: bool = False
    # one object per part of a model (a model's materials): (mesh) -> list of meshes;
    # None: the model is drawn as one object
    split_model: Callable | None = None
    # how a model file is read (path -> Mesh); None: wgpu_tex.io.load_mesh
    load_model: Callable | None = None
    # the ground truth (wgpu_tex.truth.reference): truth_shape(obj) -> the shape to trace
    # (None: the object's mesh); truth_shade(hits, shape, cam, light, texture, params, obj)
    # -> colour (..., 3) in [0, 1]. None: no ground truth for this technique
    truth_shape: Callable | None = None
    truth_shade: Callable | None = None
    # the error budget with verify: which options it may be measured at beyond the
    # table's, and whether another model may be (wgpu_tex.budget)
    budget_options: tuple = ()
    budget_models: bool = False
    # the frame-time benchmark (wgpu_tex.harness.benchmark, its floor): whether it times
    # this technique; for generated geometry also bench_options(triangles) -> (the
    # make_object options for about that many triangles, the workload's label) and
    # bench_geometry(params) -> the triangles generated for params (no view), made on the
    # CPU for the floor and pygfx: positions, normals, triangles, uvs
    benchmark: bool = False
    bench_options: Callable[[int], tuple[dict, str]] | None = None
    bench_geometry: Callable[[dict], Any] | None = None
    # the moderngl peer's GLSL port (wgpu_tex.harness.gl_peer); None: the peer cannot draw it
    gl_port: GLPort | None = None
    extra: dict = field(default_factory=dict, compare=False, hash=False)

    def constants_for(self, params: dict) -> dict:
        """The override constants for an object's ``params`` (validated)."""
        out = {}
        for param, const, choices, default in self.overrides:
            choice = params.get(param, default)
            if choice not in choices:
                raise BadInputError(f"{self.name}: {param} must be one of "
                                    f"{', '.join(map(str, choices))}, not {choice!r}")
            out[const] = choices[choice]
        if self.constants:
            out.update(self.constants(params))
        return out

    def surface_closed(self, params: dict, mesh=None) -> bool:
        """Whether the object's surface is closed, wound counter-clockwise from outside,
        and drawn with no back face on purpose: seen from outside, only front faces show."""
        if self.shows_back_faces is not None and self.shows_back_faces(params):
            return False
        if self.compute is not None:
            return bool(self.compute.closed and self.compute.closed(params))
        from wgpu_tex.scene.geometry import closed_outward
        return mesh is not None and closed_outward(mesh)

    def entry_points_for(self, params: dict) -> tuple[str, str]:
        return self.entry_points(params) if self.entry_points else ("vs_main", "fs_main")

    def shader_params_for(self, params: dict, box=None, plan=None) -> tuple:
        if not self.shader_params:
            return (0.0, 0.0, 0.0, 0.0)
        if self.box_params:
            return tuple(self.shader_params(params, box))
        if self.plan_params:
            return tuple(self.shader_params(params, plan))
        return tuple(self.shader_params(params))

    def accepts(self, option: str) -> bool:
        return option in self.options or any(o[0] == option for o in self.overrides)

    def params_for(self, options: dict, texture=None) -> dict:
        """Validated object parameters from ``options`` (None values are left out; options
        this technique does not take are ignored)."""
        given = {k: v for k, v in options.items() if v is not None and self.accepts(k)}
        params = self.make_params(given, texture) if self.make_params else given
        self.constants_for(params)
        return params


_registry: dict[str, Technique] = {}
_builtins_loaded = False


def register(tech: Technique) -> Technique:
    """Make ``tech`` available by name (replacing one of the same name)."""
    _registry[tech.name] = tech
    default_texture.cache_clear()
    return tech


def unregister(name: str) -> None:
    _registry.pop(name, None)
    default_texture.cache_clear()


BUILTIN_MODULES = ("carve", "mirror", "torus", "uv")


def _entry_point_techniques() -> list[Technique]:
    """The techniques installed packages declare in the ``wgpu_tex.techniques``
    entry-point group: each entry names a Technique or a module with ``TECHNIQUE``. One
    that fails to load is skipped with a warning naming it."""
    import warnings
    from importlib.metadata import entry_points
    out = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
            tech = getattr(obj, "TECHNIQUE", obj)
            if not isinstance(tech, Technique):
                raise TypeError(f"{ep.value} is a {type(tech).__name__}, not a Technique")
        except Exception as exc:   # a broken plugin must not stop the built-ins
            warnings.warn(f"technique plugin {ep.name!r} ({ep.value}) not loaded: {exc}",
                          stacklevel=3)
            continue
        out.append(tech)
    return out


def registry() -> dict[str, Technique]:
    """The techniques by name: the built-in ones, those of installed packages (entry
    points), then any registered."""
    global _registry, _builtins_loaded
    if not _builtins_loaded:
        _builtins_loaded = True
        import importlib
        found = [importlib.import_module(f"{__name__}.{m}").TECHNIQUE for m in BUILTIN_MODULES]
        found += _entry_point_techniques()
        _registry = {**{t.name: t for t in found}, **_registry}
        default_texture.cache_clear()
    return dict(_registry)


def names() -> tuple[str, ...]:
    """The registered techniques' names, in registry order."""
    return tuple(registry())


def default_name() -> str:
    """The technique shown first when none is named (``wgpu-tex view``, ``wgpu-tex
    course``, :func:`wgpu_tex.display.view`): the first in registry order that the
    course draws (it declares ``course_files``), else the first registered."""
    techs = registry()
    return next((t.name for t in techs.values() if t.course_files), next(iter(techs)))


def benchmarked() -> tuple[str, ...]:
    """The techniques the frame-time benchmark times (``Technique.benchmark``), in
    registry order."""
    return tuple(t.name for t in registry().values() if t.benchmark)


def get(name: str) -> Technique:
    techs = registry()
    if name not in techs:
        raise BadInputError(f"unknown technique {name!r}; choose from {', '.join(techs)}")
    return techs[name]


def default_textures() -> dict[str, TextureSlot]:
    """Every registered technique's default texture slot, by the default's name."""
    out = {}
    for tech in registry().values():
        out.setdefault(tech.texture.default, tech.texture)
    return out


@lru_cache(maxsize=None)
def default_texture(name: str):
    """The shared built-in texture called ``name`` (made on first use, then kept)."""
    slots = default_textures()
    if name not in slots:
        raise BadInputError(f"unknown default texture {name!r}; known: {', '.join(slots)}")
    return slots[name].make_default()
