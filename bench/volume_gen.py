"""Procedural volume and mip chain generation, GPU against the CPU path, same run.

For each size (default 128^3, 256^3, 512^3), interleaved ``--runs`` times:

- volume: the marble's CPU generator (``procedural.generate_marble``) against the compute
  shader (``SolidTexture``, level 0 only, waited for on the device);
- mips: the uploads of a texture of that size, the CPU box-filter chain built and every
  level written (``Texture.gpu_mips()`` off) against level 0 written and the levels made
  by compute passes (on), each waited for.

The CPU generator needs ~80 bytes per voxel (10 GiB at 512^3) and minutes there: at 512
it runs only with ``--cpu-512`` (else the line says skipped). Medians in ms and the
GPU/CPU ratio; the adapter and the load average are printed with them.

``--cold-start BEFORE`` (a checkout of the tree before this change) instead times whole
``wgpu-tex render carve`` processes, interleaved: BEFORE's default, this tree's default
(the CPU marble, GPU mips) and this tree's ``--volume marble`` (the GPU marble), with warm
caches and with a fresh, empty ``XDG_CACHE_HOME`` per run (no cached marble, no Mesa
shader cache).

    PYTHONPATH=. .venv/bin/python bench/volume_gen.py [--sizes 128 256 512] [--runs 3]
        [--cpu-512] [--json bench/volume_gen.json]
    PYTHONPATH=. .venv/bin/python bench/volume_gen.py --cold-start ../before [--runs 5]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np


def _wait(r, tex):
    """Until the GPU has made ``tex``: one texel of its last level read back (wgpu-py
    0.32's on_submitted_work_done_sync fails here)."""
    from wgpu_tex.gpu import texgen
    st = r.texture_state(tex)
    texgen.read_level(r, st.texture, st.size, st.levels - 1, (1, 1, 1))


def _gpu_volume(r, n):
    from wgpu_tex.scene.solids import SolidTexture
    tex = SolidTexture("marble", n, 0, mipmaps=False)
    t0 = time.perf_counter()
    _wait(r, tex)
    return time.perf_counter() - t0


def _cpu_volume(n):
    from wgpu_tex.scene.procedural import generate_marble
    t0 = time.perf_counter()
    vol = generate_marble((n, n, n), 0)
    return time.perf_counter() - t0, vol


def _upload(r, data, gpu_mips: bool):
    """Seconds to make a mipmapped 3D texture of ``data`` on the device."""
    from wgpu_tex.scene import textures
    tex = textures.Texture3D(data)
    old = textures.GPU_MIPS, textures.GPU_MIPS_MIN_TEXELS
    textures.GPU_MIPS, textures.GPU_MIPS_MIN_TEXELS = gpu_mips, 0
    try:
        t0 = time.perf_counter()
        _wait(r, tex)
        return time.perf_counter() - t0
    finally:
        textures.GPU_MIPS, textures.GPU_MIPS_MIN_TEXELS = old


def _process(tree, extra, out, cache=None) -> float:
    import subprocess
    import sys
    env = dict(os.environ, PYTHONPATH=str(tree))
    if cache:
        env["XDG_CACHE_HOME"] = cache
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "wgpu_tex", "render", "carve", *extra, "-o", out],
                   env=env, cwd=tree, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def cold_start(before: str, runs: int) -> dict:
    """Medians (s) of whole render processes: before's default, ours, ours --volume marble."""
    import tempfile
    from pathlib import Path
    here = Path(__file__).resolve().parent.parent
    contenders = {"before default": (Path(before).resolve(), []),
                  "after default": (here, []),
                  "after --volume marble": (here, ["--volume", "marble"])}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        png = str(Path(tmp) / "x.png")
        for tree, extra in contenders.values():
            _process(tree, extra, png)                 # warm the caches
        for mode in ("warm", "cold cache"):
            acc = {k: [] for k in contenders}
            for i in range(runs):
                order = list(contenders.items())
                for name, (tree, extra) in (order if i % 2 == 0 else order[::-1]):
                    if mode == "warm":
                        acc[name].append(_process(tree, extra, png))
                    else:
                        with tempfile.TemporaryDirectory() as cache:
                            acc[name].append(_process(tree, extra, png, cache))
            out[mode] = {k: round(statistics.median(v), 3) for k, v in acc.items()}
            print(f"{mode}: " + ", ".join(f"{k} {v:.2f} s" for k, v in out[mode].items())
                  + f"  (load {os.getloadavg()[0]:.2f})", flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[128, 256, 512])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--cpu-512", action="store_true", help="run the CPU generator at 512^3 too")
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--cold-start", metavar="BEFORE",
                    help="time whole render processes against the tree BEFORE instead")
    args = ap.parse_args(argv)
    if args.cold_start:
        print(f"load average before: {os.getloadavg()}")
        res = cold_start(args.cold_start, args.runs)
        if args.json:
            from wgpu_tex.io.atomic import atomic_path
            with atomic_path(args.json) as tmp, open(tmp, "w") as f:
                json.dump({"cold_start": res, "runs": args.runs,
                           "load_average": os.getloadavg()}, f, indent=1)
        return
    from wgpu_tex.gpu.renderer import Renderer
    from wgpu_tex.scene.solids import SolidTexture
    from wgpu_tex.scene.textures import to_rgba8
    r = Renderer()
    adapter = r.gpu.adapter.info.get("device", "?")
    print(f"adapter: {adapter}; load average before: {os.getloadavg()}")
    _gpu_volume(r, 8)                                  # pipelines built outside the timing
    _upload(r, np.zeros((8, 8, 8, 4), np.uint8), True)
    rows = []
    for n in args.sizes:
        times = {"cpu volume": [], "gpu volume": [], "cpu mips": [], "gpu mips": []}
        cpu_ok = n < 512 or args.cpu_512
        data = None
        for _ in range(args.runs):
            if cpu_ok:
                dt, vol = _cpu_volume(n)
                times["cpu volume"].append(dt)
                data = to_rgba8(vol)
                del vol
            times["gpu volume"].append(_gpu_volume(r, n))
            if data is None:       # the volume to upload: the GPU's, read back once
                data = r.read_texture(SolidTexture("marble", n, 0, mipmaps=False))
            times["cpu mips"].append(_upload(r, data, False))
            times["gpu mips"].append(_upload(r, data, True))
        med = {k: (statistics.median(v) * 1e3 if v else None) for k, v in times.items()}
        row = {"size": n, **{k.replace(" ", "_") + "_ms": (round(v, 1) if v else None)
                              for k, v in med.items()}}
        row["volume_ratio_gpu_over_cpu"] = (round(med["gpu volume"] / med["cpu volume"], 3)
                                            if med["cpu volume"] else None)
        row["mips_ratio_gpu_over_cpu"] = round(med["gpu mips"] / med["cpu mips"], 3)
        rows.append(row)
        cpu = (f"{med['cpu volume']:9.1f} ms" if med["cpu volume"] else "skipped (--cpu-512)")
        print(f"{n}^3  volume: cpu {cpu}, gpu {med['gpu volume']:9.1f} ms   "
              f"mips+upload: cpu {med['cpu mips']:9.1f} ms, gpu {med['gpu mips']:9.1f} ms "
              f"(ratio {row['mips_ratio_gpu_over_cpu']})", flush=True)
        del data
    load = os.getloadavg()
    print(f"load average after: {load}")
    if args.json:
        from wgpu_tex.io.atomic import atomic_path
        with atomic_path(args.json) as tmp, open(tmp, "w") as f:
            json.dump({"adapter": adapter, "load_average": load, "runs": args.runs,
                       "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
