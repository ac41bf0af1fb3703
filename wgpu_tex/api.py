"""The Python API: build a scene for one technique from paths/arrays and render it."""
from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Literal, Mapping, Sequence, Union, cast, overload

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.scene import orient
from wgpu_tex.scene.view import object_radius
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene import CameraSpec, Light, Scene, SceneObject
from wgpu_tex.scene.textures import Texture, Texture2D, Texture3D, texture_from_file, volume_from_file

if TYPE_CHECKING:
    from pathlib import Path

    import trimesh
    from numpy.typing import ArrayLike, DTypeLike
    from PIL import Image
    from wgpu_tex.gpu.renderer import Renderer
    from wgpu_tex.techniques import Technique

#: What ``model`` may be: a path, "builtin:NAME", a trimesh mesh or scene, a
#: (vertices, faces) pair, a Mesh, or None (the technique's built-in model).
ModelLike = Union[str, "os.PathLike[str]", "trimesh.Trimesh", "trimesh.Scene",
                  "tuple[ArrayLike, ArrayLike]", Mesh, None]
#: What ``texture`` may be: a path, an array, a PIL image, a Texture, or None.
TextureLike = Union[str, "os.PathLike[str]", "ArrayLike", "Image.Image", Texture, None]
Vec3 = Sequence[float]
Size = Union[int, "tuple[int, int]"]

BUILTIN_MODELS = ("knot", "sphere", "tetrahedron", "crate")


def shipped_file(name: str) -> Path:
    """A file from the shipped ``resources/`` folder (inside the package in a wheel, the
    top-level folder in a source checkout)."""
    from pathlib import Path
    here = Path(__file__).resolve().parent
    for cand in (here / "resources" / name, here.parent / "resources" / name):
        if cand.is_file():
            return cand
    raise BadInputError(f"shipped resource {name!r} not found next to {here}")


def builtin_mesh(name: str = "knot") -> Mesh:
    """A model the project generates (knot, sphere; crate: a textured cube) or ships
    (tetrahedron)."""
    from wgpu_tex.scene import procedural
    if name == "crate":
        return cast(Mesh, procedural.crate_mesh())
    if name == "knot":
        pos, tri = procedural.torus_knot_mesh()
    elif name == "sphere":
        pos, tri = procedural.icosphere(4)
    elif name == "tetrahedron":
        from wgpu_tex.io import read_t
        return read_t(shipped_file("tetrahedron.t"))
    else:
        raise BadInputError(f"unknown built-in model {name!r} ({', '.join(BUILTIN_MODELS)})")
    return Mesh(pos, tri, name=name, analytic="sphere" if name == "sphere" else None)


MODEL_KINDS = ("a path (.t or any mesh format trimesh reads: .obj .ply .stl .off .glb "
               ".gltf ...)", "a trimesh.Trimesh or trimesh.Scene", "a (vertices, faces) pair "
               "of arrays", "a wgpu_tex Mesh", "'builtin:NAME'", "None (the built-in model)")


def _array_mesh(pair: Any) -> Mesh:
    """A Mesh from (vertices (V, 3) of any real dtype, faces (T, 3) of integers)."""
    verts, faces = (np.asarray(a) for a in pair)
    if verts.dtype.kind not in "uif" or verts.ndim != 2 or verts.shape[1] != 3:
        raise BadInputError(f"vertices must be a (V, 3) array of real numbers, got shape "
                            f"{verts.shape} of {verts.dtype}", "model (vertices, faces)")
    if faces.size == 0:
        raise BadInputError("no faces: a point cloud cannot be drawn", "model (vertices, faces)")
    if faces.dtype.kind not in "ui" or faces.ndim != 2 or faces.shape[1] != 3:
        raise BadInputError(f"faces must be a (T, 3) array of integers, got shape "
                            f"{faces.shape} of {faces.dtype}", "model (vertices, faces)")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise BadInputError(f"faces index vertices {int(faces.min())}..{int(faces.max())}, "
                            f"outside 0..{len(verts) - 1}", "model (vertices, faces)")
    with np.errstate(over="ignore"):        # float128 beyond float64: refused as non-finite
        verts = verts.astype(np.float64)
    return Mesh(verts, faces, name="arrays")


def _mesh(model: ModelLike, load: Callable[..., Any] | None = None) -> Mesh | None:
    """``model`` (see :data:`MODEL_KINDS`) as a validated Mesh (a path read by ``load``,
    default :func:`wgpu_tex.io.load_mesh`); BadInputError naming what was given and what
    is accepted."""
    from wgpu_tex.io.meshes import mesh_from_trimesh, validate_mesh
    if model is None:
        return None
    if isinstance(model, Mesh):
        return validate_mesh(model, f"model (Mesh {model.name!r})")
    if isinstance(model, str) and model.startswith("builtin:"):
        return builtin_mesh(model.split(":", 1)[1])
    if isinstance(model, (str, os.PathLike)):
        if load is not None:
            return cast(Mesh, load(model))
        from wgpu_tex.io import load_mesh
        return load_mesh(model)
    if type(model).__module__.split(".")[0] == "trimesh":
        where = f"model ({type(model).__name__})"
        return validate_mesh(mesh_from_trimesh(model, where, name="trimesh"), where)
    if isinstance(model, (tuple, list)) and len(model) == 2:
        return validate_mesh(_array_mesh(model), "model (vertices, faces)")
    raise BadInputError(f"model: got {type(model).__module__}.{type(model).__qualname__}; "
                        "accepted: " + "; ".join(MODEL_KINDS))


def _note_own_material(tech: Technique, model: ModelLike) -> None:
    """One warning when a technique that does not draw a model's own material is given a
    model file that has one, naming the technique that would."""
    from wgpu_tex import techniques
    if tech.draws_model_material or not isinstance(model, (str, os.PathLike)) \
            or str(model).startswith("builtin:"):
        return
    from wgpu_tex.io.models import own_texture_note
    note = own_texture_note(model)
    if note:
        users = [t.name for t in techniques.registry().values() if t.draws_model_material]
        hint = f"; render it with {' or '.join(users)} to show it" if users else ""
        warnings.warn(f"{note}: {tech.name} does not draw it{hint}", stacklevel=4)


def _texture(tech: Technique, texture: Any, volume_size: Sequence[int] | None = None,
             seed: int | None = None) -> Texture | None:
    from wgpu_tex.scene.texels import texture_data
    dim = tech.texture.dimension
    if texture is None:
        return None
    if isinstance(texture, str) and texture in tech.texture.procedural:
        return cast(Texture, tech.texture.procedural[texture](volume_size,
                                                              0 if seed is None else seed))
    if isinstance(texture, Texture):
        if texture.dimension != dim:
            raise BadInputError(f"the {tech.name} technique needs a {dim.upper()} texture, got "
                                f"a {texture.dimension.upper()} one ({texture.label!r})")
        return texture
    if isinstance(texture, (str, os.PathLike)):
        if dim == "3d":
            return volume_from_file(texture, volume_size)
        return texture_from_file(texture)
    data = texture_data(texture, dim, f"{tech.name} texture ({type(texture).__name__})")
    return Texture3D(data, label="array") if dim == "3d" else Texture2D(data, label="array")


#: make_objects' own keywords (besides model and texture)
OBJECT_KEYWORDS = ("volume_size", "rotate", "wrap", "filter", "border_color", "offset", "up",
                   "front")


def known_options() -> tuple[str, ...]:
    """Every keyword :func:`make_objects` / :func:`render` take through ``**options``:
    the scene settings, the object's own keywords, and the options of every registered
    technique (its ``options``, ``overrides``, command-line options, texture option,
    ``seed``)."""
    from wgpu_tex import techniques
    names = dict.fromkeys((*SceneSettings.names(), *OBJECT_KEYWORDS, "seed"))
    for tech in techniques.registry().values():
        names.update(dict.fromkeys(tech.options))
        names.update(dict.fromkeys(o[0] for o in tech.overrides))
        names.update(dict.fromkeys(o.name for o in tech.cli_options))
        if tech.texture.option:
            names[tech.texture.option] = None
    return tuple(names)


def check_options(options: Mapping[str, Any], where: str, also: Sequence[str] = ()) -> None:
    """Refuse a keyword no technique and no scene setting knows (a typo would otherwise
    be ignored), naming it and the close matches. An option of another technique is
    let through (ignored, as before)."""
    import difflib
    known = (*known_options(), *also)
    for name in options:
        if name in known:
            continue
        close = difflib.get_close_matches(name, known, n=3, cutoff=0.6)
        hint = (f"; did you mean {' or '.join(close)}?" if close else
                f"; the keywords are {', '.join(sorted(known))}")
        raise BadInputError(f"{where}: unknown keyword {name!r}{hint}")


def _vector(value: Any, name: str, bound: float = 1e150) -> tuple[float, float, float]:
    """Three finite numbers (each within +-``bound``), refused naming ``name``."""
    if isinstance(value, (str, bytes)):
        raise BadInputError(f"{name} must be three numbers, got {value!r}")
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise BadInputError(f"{name} must be three numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise BadInputError(f"{name} must be finite (no NaN or infinity), got {value!r}")
    if np.max(np.abs(arr)) > bound:
        raise BadInputError(f"{name} must be within +-{bound:g}, got {value!r}")
    return cast("tuple[float, float, float]", tuple(float(v) for v in arr))


def make_object(technique: str, model: ModelLike = None, texture: TextureLike = None, *,
                volume_size: Sequence[int] | None = None, rotate: Vec3 = (0.0, 0.0, 0.0),
                wrap: str | None = None, filter: str | None = None,
                border_color: Sequence[float] | None = None, offset: Vec3 = (0.0, 0.0, 0.0),
                up: str = "+y", front: str | None = None, **options: Any) -> SceneObject:
    """One scene object for ``technique`` (carve, mirror, torus, uv, or any registered).

    ``model``: a path (every mesh format trimesh reads; glTF/GLB and other scenes are
    flattened with their node transforms), a ``trimesh.Trimesh`` or ``trimesh.Scene``, a
    ``(vertices, faces)`` pair of arrays, a Mesh, "builtin:NAME", or None for the
    technique's built-in model (techniques with a compute stage generate their geometry
    and refuse a model). ``texture``: a path (a raw volume for 3D textures), an array
    (uint8, uint16 or float in [0, 1]; grey, RGB or RGBA), a PIL image or a Texture; None
    for the technique's built-in default (uv: the model's own); ``wrap``/``filter``/
    ``border_color`` set its sampling. ``options``: the technique's own (mirror
    ``lookup``; torus ``radii``, ``segments``, ``tiles``; see ``wgpu-tex render --help``);
    options of another technique are ignored, a keyword no technique knows is refused.
    ``rotate`` (degrees, each within +-1e6) and ``offset`` must be finite. ``up``: the
    model's axis that points up ("+y", the default: glTF's and the course's; "+z" for
    most scans; "x", "-x", ... or "auto", which picks it by the rule of
    :func:`wgpu_tex.scene.orient.choose_up` and prints one line on stderr saying which
    and why); ``front``: the model axis that faces the camera (default: +z, or -y for a
    z-up model, see :mod:`wgpu_tex.scene.orient`). The model is turned so, before
    ``rotate``. A model with several materials drawn
    by uv is several objects: see :func:`make_objects` (this returns the first)."""
    return make_objects(technique, model, texture, volume_size=volume_size, rotate=rotate,
                        wrap=wrap, filter=filter, border_color=border_color, offset=offset,
                        up=up, front=front, **options)[0]


def make_objects(technique: str, model: ModelLike = None, texture: TextureLike = None, *,
                 volume_size: Sequence[int] | None = None, rotate: Vec3 = (0.0, 0.0, 0.0),
                 wrap: str | None = None, filter: str | None = None,
                 border_color: Sequence[float] | None = None, offset: Vec3 = (0.0, 0.0, 0.0),
                 up: str = "+y", front: str | None = None,
                 **options: Any) -> list[SceneObject]:
    """The scene objects that draw ``model`` with ``technique``: one, or one per part of
    a model whose parts the technique draws apart (uv: one per material), sharing the
    model's frame. Arguments as :func:`make_object`."""
    from wgpu_tex import techniques
    from wgpu_tex.parsing import MAX_ANGLE
    check_options(options, "make_object")
    rotate = _vector(rotate, "rotate", MAX_ANGLE)
    offset = _vector(offset, "offset")
    tech = techniques.get(technique)
    mesh = None
    if tech.compute is None:
        _note_own_material(tech, model)
        mesh = _mesh(model, tech.load_model) or builtin_mesh(tech.default_model or "knot")
    elif model is not None:
        raise BadInputError(f"the {tech.name} technique generates its own geometry and takes "
                            f"no model (got {model!r}); draw a model with "
                            f"{', '.join(t for t, x in techniques.registry().items() if x.compute is None)}")
    if mesh is not None and mesh.analytic and tech.accepts("surface"):
        if options.get("surface") is None:   # shade the shape it approximates
            options = {**options, "surface": mesh.analytic}
    slot = tech.texture
    named = options.pop(slot.option, None) if slot.option else None
    if named is not None:
        if named not in slot.procedural:
            raise BadInputError(f"{slot.option}: {named!r} is not one of "
                                f"{', '.join(slot.procedural)}")
        if texture is not None:
            raise BadInputError(f"give either texture= or {slot.option}=, not both")
        texture = named
    if texture is None and volume_size is not None and slot.sized_default:
        texture = slot.sized_default
    tex = _texture(tech, texture, volume_size, options.pop("seed", None))
    pre = _up_turn(up, front, mesh, model)
    rotation = orient.compose(rotate, pre)
    parts = tech.split_model(mesh) if tech.split_model and mesh is not None else [(mesh, None, {})]
    objects = []
    for part_mesh, part_tex, part_options in parts:
        t = tex if tex is not None else part_tex
        if t is None and (wrap or filter or border_color):
            t = techniques.default_texture(tech.texture.default).copy()
        if t is not None and (wrap or filter or border_color):
            if filter:
                t.set_filter(filter)
            if wrap or border_color:
                t.set_wrap(wrap or t.wrap, border_color)
        params = tech.params_for({**options, **part_options}, t)
        if tech.check_mesh and part_mesh is not None:
            tech.check_mesh(params, part_mesh)
        objects.append(SceneObject(technique, mesh=part_mesh, texture=t, rotation=rotation,
                                   offset=tuple(offset), params=params, pre_rotation=pre))
    return objects


def _up_turn(up: Any, front: Any, mesh: Mesh | None, model: ModelLike
             ) -> tuple[float, float, float] | None:
    """The turn (Euler angles) putting the model's ``up`` on +y and ``front`` on +z; None
    for none (up +y, front +z). ``up="auto"`` picks the axis (one line on stderr)."""
    import sys
    from wgpu_tex.apps.viewer_state import euler_xyz_degrees
    if up is None:
        up = "+y"
    if isinstance(up, str) and up.strip().lower() == "auto":
        up, why = orient.choose_up(mesh, model)
        print(f"wgpu-tex: up auto: {up} ({why})", file=sys.stderr)
    P = orient.up_front_matrix(up, front)
    return None if P is None else euler_xyz_degrees(P)


def _light(light: Any) -> Light:
    if isinstance(light, Light):
        return light
    if isinstance(light, Mapping):
        try:
            return Light(**light)
        except TypeError as exc:
            raise BadInputError(f"light: {exc}") from None
    if isinstance(light, (bool, np.bool_)):
        return Light(enabled=bool(light))
    raise BadInputError(f"light must be True/False, a Light or a dict of its fields, not "
                        f"{light!r}")


def _camera(camera: Any) -> CameraSpec | None:
    if camera is None or isinstance(camera, CameraSpec):
        return camera
    if isinstance(camera, Mapping):
        try:
            return CameraSpec(**camera)
        except TypeError as exc:
            raise BadInputError(f"camera: {exc}") from None
    raise BadInputError(f"camera must be a CameraSpec, a dict of its fields or None, not "
                        f"{type(camera).__name__}")


@dataclass(frozen=True)
class SceneSettings:
    """Everything a scene is besides its objects, written once: :func:`make_scene`,
    :func:`render`, :func:`wgpu_tex.view`, the command line and the viewer take these
    keywords. ``size``: pixels, one number or (W, H); ``projection``: "perspective" or
    "ortho"; ``fovy``: vertical field of view, degrees; ``zoom``: > 1 is closer;
    ``light``: True/False (the default light on or off), a :class:`Light` or a dict of
    its fields; ``background``: RGB in [0, 1]; ``msaa``: 1 or 4 samples per pixel;
    ``camera``: None (the course's camera: on +z, framing everything), a
    :class:`CameraSpec` or a dict of its fields; ``fit``: how the default camera frames
    the objects, "sphere" (their bounding spheres: the default) or "box" (their rotated
    bounding boxes projected, tightly: an elongated model fills the frame; see
    :func:`wgpu_tex.scene.view.box_fit`); ``quality``: "fast" (one shading sample per
    pixel), "selective" or "selective4" (the pixels the frame under-sampled shaded again
    at 2 x 2 or 4 x 4 sub-pixel positions: :mod:`wgpu_tex.graph.reshade`)."""

    size: Size = 512
    projection: str = "perspective"
    fovy: float = 40.0
    zoom: float = 1.0
    light: bool | Light | Mapping[str, Any] = True
    background: tuple[float, ...] = (0.1, 0.1, 0.12)
    msaa: int = 4
    camera: CameraSpec | Mapping[str, Any] | None = None
    fit: str = "sphere"
    quality: str = "fast"

    def __post_init__(self) -> None:
        """Refuse a wrong type or value, naming the setting (a bool is not a number)."""
        def number(name: str, lo: float, hi: float, open_lo: bool = True,
                   open_hi: bool = True) -> None:
            v = getattr(self, name)
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                                     np.floating)):
                raise BadInputError(f"{name} must be a number, got {v!r}")
            ok = np.isfinite(v) and (v > lo if open_lo else v >= lo) and \
                (v < hi if open_hi else v <= hi)
            if not ok:
                raise BadInputError(f"{name} must be in {'(' if open_lo else '['}{lo:g}, "
                                    f"{hi:g}{')' if open_hi else ']'}, got {v!r}")

        def whole(v: Any) -> bool:
            return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))

        size: Any = self.size
        pair = isinstance(size, (tuple, list, np.ndarray)) and len(size) == 2
        if not (whole(size) or (pair and all(whole(v) for v in size))):
            raise BadInputError(f"size must be a whole number of pixels or (W, H), got "
                                f"{size!r}")
        if min((size,) if whole(size) else size) < 1:
            raise BadInputError(f"size must be at least 1 pixel, got {size!r}")
        if self.projection not in ("perspective", "ortho"):
            raise BadInputError(f"projection must be 'perspective' or 'ortho', got "
                                f"{self.projection!r}")
        number("fovy", 0.0, 180.0)
        number("zoom", 1e-3, 1e3, open_lo=False, open_hi=False)
        if not isinstance(self.light, (bool, np.bool_, Light, Mapping)):
            raise BadInputError(f"light must be True/False, a Light or a dict of its "
                                f"fields, got {self.light!r}")
        bg = self.background
        if isinstance(bg, (str, bytes)) or not hasattr(bg, "__len__") or len(bg) != 3 or \
                not all(isinstance(c, (int, float, np.integer, np.floating))
                        and not isinstance(c, (bool, np.bool_)) and 0.0 <= c <= 1.0
                        for c in bg):
            raise BadInputError(f"background must be three numbers in [0, 1], got {bg!r}")
        if not whole(self.msaa) or self.msaa not in (1, 4):
            raise BadInputError(f"msaa must be 1 or 4, got {self.msaa!r}")
        from wgpu_tex.scene.objects import FITS
        if self.fit not in FITS:
            raise BadInputError(f"fit must be one of {', '.join(FITS)}, got {self.fit!r}")
        from wgpu_tex.scene.objects import QUALITIES
        if self.quality not in QUALITIES:
            raise BadInputError(f"quality must be one of {', '.join(QUALITIES)}, got "
                                f"{self.quality!r}")
        if not (self.camera is None or isinstance(self.camera, (CameraSpec, Mapping))):
            raise BadInputError(f"camera must be a CameraSpec, a dict of its fields or None, "
                                f"not {type(self.camera).__name__}")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def pick(cls, options: dict[str, Any]) -> "SceneSettings":
        """The settings among ``options`` (removed from it); the rest stay."""
        return cls(**{k: options.pop(k) for k in cls.names() if k in options})

    def scene(self, objects: Sequence[SceneObject]) -> Scene:
        if isinstance(objects, (SceneObject, str, bytes)) or not hasattr(objects, "__iter__"):
            raise BadInputError(f"objects must be a list of SceneObject (from make_object), "
                                f"got {type(objects).__name__}")
        objects = list(objects)
        for i, obj in enumerate(objects):
            if not isinstance(obj, SceneObject):
                raise BadInputError(f"objects[{i}] is {obj!r} ({type(obj).__name__}), not a "
                                    "SceneObject: make one with make_object")
        size: Any = self.size
        if isinstance(size, (int, np.integer)):
            size = (int(size), int(size))
        return Scene(objects, size=tuple(int(s) for s in size), projection=self.projection,
                     fovy=self.fovy, zoom=self.zoom, background=self.background,
                     light=_light(self.light), msaa=self.msaa, camera=_camera(self.camera),
                     fit=self.fit, selective=_selective(self.quality))


def _selective(quality: str) -> int:
    from wgpu_tex.scene.objects import QUALITIES
    return QUALITIES[quality]


def make_scene(objects: Sequence[SceneObject], **settings: Any) -> Scene:
    """A scene of ``objects`` with the :class:`SceneSettings` given as keywords (size,
    projection, fovy, zoom, light, background, msaa, camera, fit, quality)."""
    unknown = set(settings) - set(SceneSettings.names())
    if unknown:
        raise BadInputError(f"make_scene: unknown setting {', '.join(sorted(unknown))}; "
                            f"the settings are {', '.join(SceneSettings.names())}")
    return SceneSettings(**settings).scene(objects)


class RenderResult(dict[str, np.ndarray]):
    """The requested outputs by name (color, coverage, depth, normal, ids: arrays;
    camera: the image's camera, a dict: :func:`wgpu_tex.scene.poses.camera_of`), also as
    attributes."""

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"{name!r} was not requested; this result has "
                                 f"{', '.join(self)}") from None

    def _repr_png_(self) -> bytes | None:
        """Notebooks show the colour output inline (when it was requested)."""
        if "color" not in self:
            return None
        from wgpu_tex.io.encode import png_bytes
        return png_bytes(self["color"])


def straight_alpha(color: np.ndarray, background: Sequence[float],
                  dtype: DTypeLike | None = None) -> np.ndarray:
    """A colour image rendered with coverage in its alpha, over ``background``, as straight
    (not premultiplied) RGBA: rgb = (c - (1 - a) bg) / a, 0 where nothing covers; returned
    as ``dtype`` (default: the input's; uint8 rounds once, at the end)."""
    dtype = np.dtype(dtype or color.dtype)
    c = color.astype(np.float64) / (255.0 if color.dtype == np.uint8 else 1.0)
    a = c[..., 3:4]
    bg = np.asarray(background, dtype=np.float64)[:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        rgb = np.where(a > 0, (c[..., :3] - (1.0 - a) * bg) / np.where(a > 0, a, 1.0), 0.0)
    out = np.concatenate([np.clip(rgb, 0.0, 1.0) if dtype == np.uint8 else rgb, a], axis=-1)
    return np.round(out * 255).astype(np.uint8) if dtype == np.uint8 else out.astype(dtype)


@overload
def render(technique: str, model: ModelLike = None, texture: TextureLike = None, *,
           outputs: Literal[None] = None, dtype: DTypeLike = np.uint8,
           transparent: bool = False, renderer: Renderer | None = None,
           max_error: float | None = None, verify: bool = False,
           **options: Any) -> np.ndarray: ...


@overload
def render(technique: str, model: ModelLike = None, texture: TextureLike = None, *,
           outputs: Sequence[str], dtype: DTypeLike = np.uint8,
           transparent: bool = False, renderer: Renderer | None = None,
           max_error: float | None = None, verify: bool = False,
           **options: Any) -> RenderResult: ...


def render(technique: str, model: ModelLike = None, texture: TextureLike = None, *,
           outputs: Sequence[str] | None = None, dtype: DTypeLike = np.uint8,
           transparent: bool = False, renderer: Renderer | None = None,
           max_error: float | None = None, verify: bool = False,
           **options: Any) -> np.ndarray | RenderResult:
    """Render ``model`` with ``technique``; returns uint8 (H, W, 4), row 0 = top.

    ``options``: the scene's :class:`SceneSettings` (size, projection, fovy, zoom, light,
    background, msaa -- default 4, or 1 for a float32 image -- and camera) and the
    object's options (see :func:`make_object`: rotate, wrap, filter, the technique's own).

    ``model``: a path (.t or any mesh format trimesh reads), a trimesh Trimesh or Scene,
    a ``(vertices, faces)`` pair, a Mesh, or None for the built-in one. ``texture``: a
    path, an array, a PIL image or a Texture (a raw volume or a (D, H, W, C) array for
    carve), None for the built-in default. ``camera``: a :class:`CameraSpec` (or dict);
    ``light``: True/False or a :class:`Light`. ``dtype=np.float32``: the unclamped float
    image (msaa 1). ``transparent``: the background's alpha is 0 and edge pixels carry
    their coverage, as straight alpha. ``outputs``: a tuple of color, coverage, depth,
    normal, ids (which part each pixel shows), camera: returns a :class:`RenderResult` of just those (see
    ``Renderer.render_outputs``; ``camera``: the image's intrinsics and pose in the
    model file's own frame, a dict, :func:`wgpu_tex.scene.poses.camera_of`). ``max_error``: the cheapest settings the error model
    predicts within that many levels RMS (:mod:`wgpu_tex.budget`); with ``verify=True``
    the candidates are measured against the float64 truth of this scene and the cheapest
    measured within it is returned (:mod:`wgpu_tex.budget.verified`: a CPU cost of 0.2-5 s).
    Other options: see :func:`make_object`."""
    from wgpu_tex.gpu.renderer import COLOR_FORMAT, FLOAT_FORMAT, HALF_FORMAT, default_renderer
    floating = np.dtype(dtype) == np.float32
    if not floating and np.dtype(dtype) != np.uint8:
        raise BadInputError(f"dtype must be uint8 or float32, not {np.dtype(dtype)}")
    check_options(options, "render")
    object_options = dict(options)
    if object_options.get("msaa") is None:
        object_options["msaa"] = 1 if floating else 4
    settings = SceneSettings.pick(object_options)
    if floating and settings.msaa != 1:
        raise BadInputError("a float32 render has msaa 1 (WebGPU cannot multisample rgba32float)")
    objs = make_objects(technique, model, texture, **object_options)
    obj = objs[0]
    if verify and max_error is None:
        raise BadInputError("verify=True checks an error budget: give max_error= too")
    if max_error is not None:
        if len(objs) > 1:
            raise BadInputError(f"max_error: the error budget renders one object; this model "
                                f"is {len(objs)} parts (one per material)")
        return _render_budget(technique, model, texture, object_options, obj, max_error,
                              renderer, settings, verify=verify,
                              plain=outputs is None and not floating and not transparent)
    scene = settings.scene(objs)
    wanted = ("color",) if outputs is None else tuple(o for o in outputs if o != "camera")
    camera_only = outputs is not None and "camera" in outputs and not wanted
    if transparent and "coverage" not in wanted and not camera_only:
        wanted += ("coverage",)
    # a transparent image is resolved in half floats: straight alpha from 8-bit values
    # would lose up to 2 levels on faint edges
    fmt = FLOAT_FORMAT if floating else (HALF_FORMAT if transparent else COLOR_FORMAT)
    got: dict[str, np.ndarray] = ({} if camera_only else
                                  (renderer or default_renderer()).render_outputs(scene, wanted,
                                                                                  fmt))
    if outputs is not None and "camera" in outputs:   # nothing rendered for it
        from wgpu_tex.scene.poses import camera_of
        got["camera"] = cast(np.ndarray, camera_of(scene))   # a dict: typed with the arrays
    if transparent and "color" in got:
        got["color"] = straight_alpha(got["color"], scene.background, dtype)
    if outputs is None:
        return got["color"]
    return RenderResult({k: got[k] for k in outputs})


def _render_budget(technique: str, model: ModelLike, texture: TextureLike,
                   options: dict[str, Any], obj: SceneObject, max_error: float,
                   renderer: Renderer | None, settings: SceneSettings, *, plain: bool,
                   verify: bool = False) -> np.ndarray:
    """:func:`render` with ``max_error``: the budget's settings on ``obj``, supersampled
    when they say so; with ``verify``, measured on the truth first."""
    from wgpu_tex import budget
    from wgpu_tex.budget import verified
    from wgpu_tex.gpu.renderer import default_renderer
    if not plain:
        raise BadInputError("max_error renders the uint8 colour image only (no outputs=, "
                            "float32 or transparent)")
    scene = settings.scene([obj])
    choice = budget.plan(technique, model, texture, options, scene, max_error, verify)
    return verified.render_budget(renderer or default_renderer(), scene, choice, verify)[0]


def layout_row(objects: Sequence[SceneObject], spacing: float = 2.1) -> list[SceneObject]:
    """Scale every object to unit radius and place them side by side along x, centred."""
    n = len(objects)
    for k, obj in enumerate(objects):
        obj.scale = 1.0 / object_radius(obj)
        obj.offset = ((k - (n - 1) / 2.0) * spacing, 0.0, 0.0)
    return list(objects)


PAGE_SUFFIXES = (".html", ".htm")
DEFAULT_PAGE_MB = 64.0     # embedded data a page takes unless max_mb says otherwise


def export_html(path: str | os.PathLike[str], technique: str | Sequence[SceneObject],
                model: ModelLike = None, texture: TextureLike = None, *,
                renderer: Renderer | None = None, max_mb: float = DEFAULT_PAGE_MB,
                title: str | None = None, **options: Any) -> int:
    """Write one self-contained HTML page (no network, opens from ``file://``) that draws
    the scene :func:`render` would draw with the browser's WebGPU, from the same WGSL,
    the same compiled plan and the same textures, and turns it with the mouse
    (trackball, wheel zoom). ``technique`` and ``model``, ``texture``, ``options``: as
    :func:`render`; or ``technique`` is a list of SceneObject (e.g. :func:`layout_row`)
    and ``options`` the scene settings. ``max_mb``: the most data (MiB, uncompressed)
    the page may embed; a bigger scene is refused with its size. Returns the page's
    size in bytes."""
    from wgpu_tex.gpu.renderer import default_renderer
    from wgpu_tex.gpu.webplan import web_plan
    from wgpu_tex.io.atomic import check_output_path
    from wgpu_tex.web.page import TITLE, write_page
    check_options(options, "export_html")
    check_output_path(path, PAGE_SUFFIXES, "output page")
    if isinstance(max_mb, bool) or not isinstance(max_mb, (int, float)) or \
            not (np.isfinite(max_mb) and max_mb > 0):
        raise BadInputError(f"max_mb must be a positive number of MiB, got {max_mb!r}")
    opts = dict(options)
    settings = SceneSettings.pick(opts)
    if isinstance(technique, str):
        objs = make_objects(technique, model, texture, **opts)
        name = technique
    else:
        if model is not None or texture is not None or opts:
            raise BadInputError("export_html with a list of objects takes scene settings "
                                f"only, not model, texture or {', '.join(opts) or 'options'}")
        objs = list(technique)
        name = "+".join(dict.fromkeys(getattr(o, "technique", "?") for o in objs))
    scene = settings.scene(objs)
    doc, blob = web_plan(renderer or default_renderer(), scene, int(max_mb * 2 ** 20))
    return write_page(path, doc, blob.base64(), title or f"{TITLE}: {name}")
