"""``wgpu-tex turntable``: a headless rotation about the y axis (the model's up axis: with
``--up`` the up turn comes first), written as a GIF (pillow)
or an MP4 (imageio-ffmpeg). Between frames only the object's rotation changes, so the
renderer re-uses its pipelines, buffers, textures and bind groups; each frame costs one
uniform write, one draw and one readback."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from wgpu_tex.errors import BadInputError

MAX_FRAMES = 100_000


def check_frames(frames: int) -> None:
    """Refuse a frame count outside 1..MAX_FRAMES (before a rotation is computed)."""
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) \
            or not 1 <= frames <= MAX_FRAMES:
        raise BadInputError(f"--frames must be a whole number in 1..{MAX_FRAMES}, got {frames!r}")


def frames_bytes(frames: int, size, kind: str = "gif") -> int:
    """The host memory the kept frames take: RGB uint8 each, and for a GIF their stacked
    copy handed to the encoder."""
    w, h = (int(s) for s in size)
    return frames * w * h * 3 * (2 if kind == "gif" else 1)


def check_memory(frames: int, size, msaa: int = 4, kind: str = "gif") -> None:
    """Refuse, before rendering, a turntable whose frames (and one frame's render) would
    take more than the memory budget, or whose size is over the texture limit."""
    from wgpu_tex.apps.outputs import check_render_size, render_bytes
    from wgpu_tex.io import limits
    check_frames(frames)
    check_render_size(size, msaa)
    w, h = (int(s) for s in size)
    limits.check_memory(frames_bytes(frames, size, kind) + render_bytes(size, msaa),
                        f"a turntable of {frames} frames of {w}x{h} (--frames, --size)")


def turntable_rotations(base_rotation, frames: int) -> list[tuple[float, float, float]]:
    """Euler angles (rx, ry, rz) for ``frames`` evenly spaced turns about the world y axis,
    applied after ``base_rotation`` (the last frame stops one step short of a full turn,
    so the loop does not repeat a frame)."""
    check_frames(frames)
    from wgpu_tex.scene.camera import rotation_matrix
    from wgpu_tex.apps.viewer_state import axis_angle_matrix, euler_xyz_degrees
    base = rotation_matrix(*base_rotation)
    return [euler_xyz_degrees(axis_angle_matrix((0, 1, 0), 360.0 * i / frames) @ base)
            for i in range(frames)]


def render_turntable(scene, renderer, frames: int, progress: bool = True) -> list[np.ndarray]:
    """Render ``frames`` images of ``scene``'s objects turning about y; uint8 RGB each.
    ``progress``: a bar on stderr when it is a terminal (none elsewhere)."""
    check_frames(frames)
    from tqdm import tqdm
    bases = [obj.rotation for obj in scene.objects]
    per_object = [turntable_rotations(b, frames) for b in bases]
    images = []
    spec = scene.camera
    try:
        if getattr(scene, "fit", "sphere") == "box":
            scene.camera = _box_camera(scene, per_object, frames)
        for i in tqdm(range(frames), desc="turntable", unit="frame", file=sys.stderr,
                      disable=None if progress else True):
            for obj, rots in zip(scene.objects, per_object):
                obj.rotation = rots[i]
            images.append(renderer.render(scene)[..., :3].copy())
    finally:
        scene.camera = spec
        for obj, b in zip(scene.objects, bases):
            obj.rotation = b
    return images


def _box_camera(scene, per_object, frames: int):
    """``fit="box"`` for a turntable: one camera for every frame (no breathing), the
    widest of the frames' box fits: the eye distance (perspective) or the framed
    half-height (ortho, as the camera's ``radius``) fixed in the scene's CameraSpec."""
    from dataclasses import replace
    from wgpu_tex.scene import CameraSpec
    from wgpu_tex.scene.view import frame_view
    spec = scene.camera or CameraSpec()
    if spec.radius is not None or spec.look_at is not None or spec.distance is not None:
        return scene.camera                   # fixed already: nothing fitted
    cams = []
    for i in range(frames):
        for obj, rots in zip(scene.objects, per_object):
            obj.rotation = rots[i]
        cams.append(frame_view(scene).camera)
    if scene.projection == "ortho":
        return replace(spec, radius=max(c.frame_radius for c in cams))
    return replace(spec, distance=max(c.eye_distance for c in cams))


GIF = (".gif",)
VIDEO = (".mp4", ".m4v", ".mov", ".mkv")


def check_output(path, seconds: float) -> str:
    """Validate the output before any rendering; returns 'gif' or 'video'."""
    import math
    suffix = Path(path).suffix.lower()
    if not (math.isfinite(seconds) and seconds > 0):
        raise BadInputError(f"--seconds must be positive, got {seconds}")
    if suffix in GIF + VIDEO:
        from wgpu_tex.apps.options import check_output as check_path
        check_path(path, GIF + VIDEO, "turntable output")
    if suffix in GIF:
        return "gif"
    if suffix in VIDEO:
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise BadInputError(f"writing {suffix} needs imageio-ffmpeg: pip install imageio-ffmpeg "
                                "(or write a .gif)") from None
        return "video"
    raise BadInputError("turntable output must end in .gif or .mp4", path)


def write_animation(path, images: list[np.ndarray], seconds: float) -> None:
    """Write ``images`` as a looping GIF or an MP4 (H.264, yuv420p) lasting ``seconds``,
    atomically (a temporary file in the same folder, keeping the suffix that tells
    pillow / ffmpeg the container, renamed once whole)."""
    import imageio.v3 as iio
    from wgpu_tex.io.atomic import atomic_path
    kind = check_output(path, seconds)
    fps = len(images) / seconds

    def write(tmp):
        if kind == "gif":   # encoded in memory: a failed write then leaves no open plugin
            data = iio.imwrite("<bytes>", np.stack(images), plugin="pillow", extension=".gif",
                               duration=1000.0 / fps, loop=0)
            with open(tmp, "wb") as f:
                f.write(data)
            return
        import imageio.v2 as iio2
        with iio2.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=8,
                             macro_block_size=8, pixelformat="yuv420p") as w:
            for img in images:
                w.append_data(img)

    with atomic_path(path) as tmp:
        write(tmp)


def cmd_turntable(args):
    from wgpu_tex.apps import options
    from wgpu_tex.apps.options import objects_from_args as _objects, scene_from_args as _scene
    from wgpu_tex.gpu.renderer import default_renderer
    kind = check_output(args.output, args.seconds)
    check_memory(args.frames, args.size, args.msaa, kind)
    scene = _scene(args, _objects(args, args.technique))
    r = default_renderer()
    quiet = getattr(args, "quiet", False) or options.QUIET   # -q here or before the command
    images = render_turntable(scene, r, args.frames, progress=not quiet)
    if args.explain:
        print(r.last_plan.explain())
    write_animation(args.output, images, args.seconds)
    w, h = scene.size
    options.say(f"wrote {args.output} ({args.frames} frames, {w}x{h}, {args.seconds:g} s)")


def add_commands(sub, add_common, add_technique_options):
    from wgpu_tex.apps.options import technique_names
    TECHNIQUES = technique_names()
    t = sub.add_parser("turntable", help="render a rotation about the y axis to a GIF or MP4",
                       description="Render TECHNIQUE turning once about the vertical axis, headless, "
                                   "to an animated GIF or (with imageio-ffmpeg) an MP4.")
    t.add_argument("technique", choices=TECHNIQUES, help="the technique to turn: " + ", ".join(TECHNIQUES))
    t.add_argument("-o", "--output", required=True, help="output file, .gif or .mp4")
    from wgpu_tex.apps.options import in_range, positive_int
    t.add_argument("--frames", type=positive_int, default=36,
                   help=f"frames in one turn, 1..{MAX_FRAMES} (default 36; all are kept in "
                        "memory until written: frames x W x H x 3 bytes, x 2 for a GIF, "
                        "within --max-memory)")
    t.add_argument("--seconds", type=in_range(0.0, 3600.0, open_hi=False), default=3.0,
                   help="length of one turn (default 3)")
    add_technique_options(t)
    add_common(t)
    from wgpu_tex.apps.options import add_camera_light
    add_camera_light(t)         # --fit, --view, --look-at, --light-dir ... as render has them
    t.set_defaults(func=cmd_turntable)
