"""Before/after for a shader change, interleaved frame by frame in one process: this
checkout's renderer, the same renderer compiling the WGSL of another folder (``--before``:
e.g. ``git show main:wgsl/torus.wgsl > /tmp/before/torus.wgsl``, every file of wgsl/), and
the moderngl port (wgpu_tex/harness/gl_peer.py), on the peers benchmark's scenes. Prints per
case the medians and the per-round ratios moderngl/after, moderngl/before, after/before,
and the largest pixel difference between before and after; the same ratios of the
process's CPU time per frame (every thread: llvmpipe's rasterizer threads run in the
process), which another user's load on the machine disturbs less than wall time.

    PYTHONPATH=. .venv/bin/python bench/wgsl_ab.py --before /tmp/before [--size 1024] [--rounds 10]
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main(argv=None) -> int:
    from wgpu_tex.harness.benchmark import default_model
    from wgpu_tex.harness.gl_peer import ModernGLPeer, scene_inputs
    from wgpu_tex.harness.peers import _scene_for
    from wgpu_tex.gpu import renderer as rmod, shaders
    from wgpu_tex.gpu.device import get_gpu
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--before", required=True, help="folder with the WGSL files before the change")
    p.add_argument("--techniques", nargs="+", default=["torus", "carve", "mirror"])
    p.add_argument("--msaa", nargs="+", type=int, default=[1, 4])
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--rounds", type=int, default=10)
    a = p.parse_args(argv)
    before = Path(a.before)
    gpu = get_gpu()
    after_r = rmod.Renderer(gpu)
    before_r = rmod.Renderer(gpu)
    original = shaders.shader_source

    def from_before(name, with_common=True):
        src = (before / name).read_text()
        if not with_common:
            return src, 0
        common = (before / "common.wgsl").read_text()
        return common + ("" if common.endswith("\n") else "\n") + src, common.count("\n")

    print(f"adapter {gpu.summary()}")
    for tech in a.techniques:
        for msaa in a.msaa:
            _, scene = _scene_for(tech, a.size, msaa, default_model())
            img_after = after_r.render(scene)
            rmod.shader_source = from_before        # the before renderer compiles its modules now
            try:
                img_before = before_r.render(scene)
            finally:
                rmod.shader_source = original
            gl = ModernGLPeer(scene_inputs(scene))
            runs = {"after": lambda: after_r.render(scene), "before": lambda: before_r.render(scene),
                    "moderngl": gl.frame}
            t = {k: [] for k in runs}
            cpu = {k: [] for k in runs}
            names = list(runs)
            for i in range(a.rounds + 2):
                # rotating order: with identical shaders the first of each round was 4-7 %
                # slower in wall time (not in CPU time) when the order was fixed
                for k in names[i % 3:] + names[:i % 3]:
                    f = runs[k]
                    t0, c0 = time.perf_counter(), time.process_time()
                    f()
                    if i >= 2:
                        t[k].append((time.perf_counter() - t0) * 1e3)
                        cpu[k].append((time.process_time() - c0) * 1e3)
            t = {k: np.array(v) for k, v in t.items()}
            cpu = {k: np.array(v) for k, v in cpu.items()}
            d = np.abs(img_after[..., :3].astype(int) - img_before[..., :3].astype(int))
            print(f"{tech:<6} msaa {msaa}: after {np.median(t['after']):.1f} ms, before "
                  f"{np.median(t['before']):.1f}, moderngl {np.median(t['moderngl']):.1f}; "
                  f"moderngl/after {np.median(t['moderngl'] / t['after']):.3f}, moderngl/before "
                  f"{np.median(t['moderngl'] / t['before']):.3f}, after/before "
                  f"{np.median(t['after'] / t['before']):.3f}; pixels: max diff {d.max()}, "
                  f"{(d.max(-1) > 0).mean():.4%} differ", flush=True)
            print(f"{'':<6}   CPU time (all threads): after {np.median(cpu['after']):.1f} ms, before "
                  f"{np.median(cpu['before']):.1f}, moderngl {np.median(cpu['moderngl']):.1f}; "
                  f"moderngl/after {np.median(cpu['moderngl'] / cpu['after']):.3f}, moderngl/before "
                  f"{np.median(cpu['moderngl'] / cpu['before']):.3f}, after/before "
                  f"{np.median(cpu['after'] / cpu['before']):.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
