"""Peers benchmark with the defaults bench/README.md reports ("Peers"): the lit, textured
65,536-triangle torus and the carve and mirror bunny at 1024x1024 with readback, msaa 1
and 4, drawn by this renderer interleaved frame by frame with moderngl (a port of the
techniques' shaders), pyrender, PyVista/VTK and Open3D (those installed: ``pip install
-e .[peers]``), their one-shot cold starts and peak memory; writes bench/peers.json,
bench/peers.md and the contact sheet bench/peers.png. The harness is
wgpu_tex.harness.peers (also ``wgpu-tex bench --peers``), so the options are the same:

    PYTHONPATH=. .venv/bin/python bench/peers.py [--quick] [--frames N] [--peer moderngl]
"""
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from wgpu_tex.harness import benchmark  # noqa: E402


def main(argv=None) -> int:
    import argparse
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    benchmark.add_arguments(p)
    p.set_defaults(peers=True, json=str(HERE / "peers.json"), plot=str(HERE / "peers.png"),
                   markdown=str(HERE / "peers.md"))
    benchmark.cmd_bench(p.parse_args(argv))
    return 0


if __name__ == "__main__":
    sys.exit(main())
