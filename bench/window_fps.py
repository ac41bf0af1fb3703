"""Frame rate of the desktop window: the viewer's own draw path (surface texture as the
target, no readback), each technique animating for ``--seconds``, then the last window
frame saved (the viewer's F12 path) and compared with an offscreen render of the same
state: the number sits beside the evidence that the window drew the right picture.

Needs a display: ``xvfb-run -a`` works (on lavapipe, and on a native GPU whose Vulkan
driver can present to that X server). The canvas runs uncapped (max_fps 1000, vsync
off), so the rate is the renderer's, not the monitor's.

    PYTHONPATH=. python bench/window_fps.py [--seconds 4] [--size 512] [--json F]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from wgpu_tex import api
from wgpu_tex.harness import benchmark
from wgpu_tex.apps import window  # noqa: E402
from wgpu_tex.apps.viewer_state import ViewerState  # noqa: E402

TECHNIQUES = ("carve", "mirror", "torus")
MIN_FRAMES = 3


def run(seconds: float, size: int) -> dict:
    from wgpu_tex.io import load_image
    shots = Path(tempfile.mkdtemp(prefix="wgpu_tex_window_fps_"))
    os.environ[window.SCREENSHOT_ENV] = str(shots)
    factories = {t: (lambda t=t: api.make_object(t)) for t in TECHNIQUES}
    state = ViewerState(technique=TECHNIQUES[0], running=True)
    scene = api.make_scene([], size=size, msaa=4)
    viewer = window.Viewer(scene, factories, state, out=lambda s: None, max_fps=1000.0, vsync=False)
    loop = viewer.open()
    counters = viewer.renderer.counters
    start = {}
    results = {}

    def start_phase(i):
        state.technique, state.running = TECHNIQUES[i], True
        viewer.canvas.request_draw()
        # the first frames of a technique build its pipeline and upload its data: the
        # timing starts a second later (timers fire late while a frame blocks the loop)
        loop.call_later(1.0, lambda: begin_timing(i))

    def begin_timing(i):
        start.update(t=time.perf_counter(), n=counters["window_frames"])
        loop.call_later(seconds, lambda: stop_phase(i))

    def stop_phase(i):
        frames, dt = counters["window_frames"] - start["n"], time.perf_counter() - start["t"]
        if frames < MIN_FRAMES:                # a slow adapter: time a few frames at least
            loop.call_later(0.1, lambda: stop_phase(i))
            return
        results[TECHNIQUES[i]] = {"frames": frames, "seconds": dt, "fps": frames / dt,
                                  "frame_ms": 1000.0 * dt / frames if frames else None}
        state.running = False                  # the next frame shows a state that stays put
        viewer.screenshot_pending = 1
        viewer.canvas.request_draw()
        loop.call_later(0.5, lambda: check_phase(i))

    def check_phase(i):
        tech = TECHNIQUES[i]
        shot = load_image(shots / f"wgpu-tex-{viewer.screenshots:04d}.png")[..., :3].astype(int)
        h, w = shot.shape[:2]
        offscreen = api.make_scene([], size=(w, h), msaa=scene.msaa, background=scene.background)
        state.apply(offscreen, viewer.object(tech))
        ref = viewer.renderer.render(offscreen)[..., :3].astype(int)
        results[tech]["window_vs_offscreen_max"] = int(np.abs(shot - ref).max())
        if i + 1 < len(TECHNIQUES):
            start_phase(i + 1)
        else:
            viewer.canvas.close()

    start_phase(0)
    loop.run()
    if viewer.error is not None:
        raise viewer.error
    return {"meta": benchmark.meta(viewer.renderer.gpu), "size": size, "msaa": scene.msaa,
            "surface_format": viewer.surface.format, "draw_format": viewer.format,
            "techniques": results}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=4.0, help="timed seconds per technique")
    p.add_argument("--size", type=int, default=512, help="window size in pixels (square)")
    p.add_argument("--json", help="write the results here")
    p.add_argument("--surface-format", default=None, metavar="FORMAT",
                   help="try this surface format first (e.g. bgra8unorm-srgb, as Windows and "
                        "macOS adapters prefer); default: the viewer's order")
    a = p.parse_args(argv)
    if a.surface_format:
        from wgpu_tex.gpu import surface
        surface.SURFACE_FORMATS = (a.surface_format, *surface.SURFACE_FORMATS)
    res = run(a.seconds, a.size)
    print(f"{res['meta']['adapter']} ({res['meta']['backend']}), window {a.size}px, msaa 4, "
          f"surface {res['surface_format']}")
    for tech, r in res["techniques"].items():
        ms = f"{r['frame_ms']:.2f} ms" if r["frame_ms"] else "-"
        print(f"  {tech:<7} {r['fps']:8.1f} frames/s  ({ms} a frame, {r['frames']} frames); "
              f"window vs offscreen: max {r['window_vs_offscreen_max']} levels")
    if a.json:
        from wgpu_tex.io.atomic import write_text
        write_text(a.json, json.dumps(res, indent=1))
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
