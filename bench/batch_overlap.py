"""A batch with its next job's frame submitted before this job's pixels are read back
(``wgpu_tex.apps.batch.IN_FLIGHT`` 2) against one frame at a time (1), in one process.

The jobs of ``bench/batch.py`` (carve, mirror, torus x ``--views`` turns about y, carve and
mirror on ``--model``, ``--size`` px, msaa 4), after one warm pass: ``--rounds`` rounds,
each running every technique's jobs through ``render_each`` and the PNG writer thread,
once per depth, the depths' order alternating round by round (ABBA: no order bias);
with ``--block B`` each technique's jobs go in blocks of B, each block once per depth
(order alternating block by block), so both depths see the same moment's load.
Reported per technique and depth: the median ms per image over the rounds (wall clock,
and CPU time of all this process's threads, lavapipe's included), and the
median of the per-block ratios depth 2 / depth 1 (below 1: the overlap helps) and the
share of blocks where depth 2 was the faster.

    PYTHONPATH=. .venv/bin/python bench/batch_overlap.py --views 20 --size 512 --model ../shared/data/models/bunny.t --json bench/batch_overlap.json
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch import TECHNIQUES, _load, jobs, report  # noqa: E402  (bench/batch.py)

DEPTHS = (1, 2)


def run(views: int, size: int, model: str | None, rounds: int, block_size: int = 0,
        log=print) -> dict:
    from wgpu_tex.apps import batch as B
    from wgpu_tex.gpu.device import get_gpu
    res = {"adapter": get_gpu().summary(), "jobs": len(TECHNIQUES) * views, "size": size,
           "msaa": 4, "cpus": os.cpu_count(), "model": model or "built-in", "rounds": rounds,
           "block": block_size or views,
           "load_average_start": _load()}
    todo = jobs(views, model, size)
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)

        def block(tech, depth, folder, part=slice(None)):
            mine = B._as_jobs([[t, *o, "-o", str(cwd / folder / n)] for t, o, n in todo
                               if t == tech][part])
            t0, c0 = time.perf_counter(), time.process_time()
            done = list(B.write_behind(B.render_each(mine, depth)))
            secs = (time.perf_counter() - t0) / len(mine)
            cpu_ms[tech][depth].append((time.process_time() - c0) / len(mine) * 1e3)
            assert all(d.status == "ok" for d in done), [d.error for d in done]
            return secs
        cpu_ms = {t: {d: [] for d in DEPTHS} for t in TECHNIQUES}   # all our threads
        for tech in TECHNIQUES:
            block(tech, 1, "warm")
        cpu_ms = {t: {d: [] for d in DEPTHS} for t in TECHNIQUES}
        ms = {t: {d: [] for d in DEPTHS} for t in TECHNIQUES}
        step = block_size or views
        flip = 0
        for k in range(rounds):
            for tech in TECHNIQUES:
                for start in range(0, views, step):
                    order = DEPTHS if flip % 2 == 0 else DEPTHS[::-1]
                    flip += 1
                    for d in order:
                        ms[tech][d].append(block(tech, d, f"r{k}d{d}",
                                                 slice(start, start + step)) * 1e3)
            log(f"round {k}: " + ", ".join(f"{t} {[round(ms[t][d][-1], 1) for d in DEPTHS]}"
                                           for t in TECHNIQUES))
        from wgpu_tex.io import load_image
        import numpy as np
        same = all(np.array_equal(load_image(cwd / "r0d1" / n), load_image(cwd / "r0d2" / n))
                   for _, _, n in todo)
    res["per_image_ms"] = {t: {f"depth_{d}": round(statistics.median(v[d]), 1) for d in DEPTHS}
                           for t, v in ms.items()}
    res["depth_2_over_depth_1"] = {
        t: round(statistics.median(a / b for a, b in zip(v[2], v[1])), 3) for t, v in ms.items()}
    res["cpu_ms_per_image"] = {t: {f"depth_{d}": round(statistics.median(v[d]), 1)
                                   for d in DEPTHS} for t, v in cpu_ms.items()}
    res["cpu_depth_2_over_depth_1"] = {
        t: round(statistics.median(a / b for a, b in zip(v[2], v[1])), 3) for t, v in cpu_ms.items()}
    res["depth_2_faster_share"] = {
        t: round(sum(a < b for a, b in zip(v[2], v[1])) / len(v[1]), 2) for t, v in ms.items()}
    res["per_round_ms"] = {t: {f"depth_{d}": [round(x, 1) for x in v[d]] for d in DEPTHS}
                           for t, v in ms.items()}
    res["images_identical"] = same
    res["load_average_end"] = _load()
    return res


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--views", type=int, default=8)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--model", default=None)
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--block", type=int, default=0, help="jobs per block (default: all of a technique's)")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    return report(run(a.views, a.size, os.path.abspath(a.model) if a.model else None,
                      a.rounds, a.block), a.json)


if __name__ == "__main__":
    raise SystemExit(main())
