"""Frame-time benchmark with the defaults bench/README.md reports: every technique at
256-2048 px on the bunny (torus: a 65,536-triangle grid) and at 1e3-2e6 triangles (torus
knot / torus grid) at 512 px, beside the floor and pygfx; writes bench/frame_time.json
and bench/frame_time.png. The harness is wgpu_tex.harness.benchmark (also ``wgpu-tex bench``),
so the options are the same:

    PYTHONPATH=. .venv/bin/python bench/frame_time.py [--quick] [--rotation]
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
    p.set_defaults(json=str(HERE / "frame_time.json"), plot=str(HERE / "frame_time.png"),
                   markdown=str(HERE / "frame_time.md"))
    benchmark.cmd_bench(p.parse_args(argv))
    return 0


if __name__ == "__main__":
    sys.exit(main())
