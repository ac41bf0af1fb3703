"""bench/scale.py's report from its results (no timing asserted): the ratios in the
tables are those of the numbers measured in the same run, the parts skipped are left out,
and the plot is written; and its torus models are closed, outward and of the size asked."""
import argparse
import importlib.util
import sys
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]


def _scale():
    spec = importlib.util.spec_from_file_location("bench_scale", ROOT / "bench" / "scale.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_scale"] = mod
    spec.loader.exec_module(mod)
    return mod


RESULTS = {
    "adapter": "llvmpipe (lavapipe)", "vtk": "9.x",
    "one_shot": [{"millions": 1, "triangles": 1000, "file_bytes": 2e6,
                  "render": {"wall_s": 2.0, "rss_mib": 300.0},
                  "load": {"wall_s": 1.0, "rss_mib": 200.0},
                  "pyvista": {"wall_s": 4.0, "rss_mib": 600.0}}],
    "per_frame": [{"millions": 1, "triangles": 1000,
                   "wgpu_tex": {"frame_s": 0.1, "first_s": 0.5, "rss_mib": 1.0},
                   "pyvista": {"frame_s": 0.4, "first_s": 0.9, "rss_mib": 1.0}}],
    "batch": {"models": 2, "jobs": 4, "triangles": [10, 20], "budget": "256M",
              "base_mib": 100.0, "budget_mib": 256.0,
              "runs": {"wgpu_tex": {"samples": [(0.0, 50.0), (1.0, 300.0)], "wall_s": 1.0,
                                    "written": 4, "peak_mib": 300.0}}},
}


def test_the_report_gives_the_ratios_of_the_same_run(tmp_path):
    scale = _scale()
    args = argparse.Namespace(argv=["--sizes", "1"], frames=4)
    text = scale.markdown(RESULTS, args)
    row = next(line for line in text.splitlines() if line.startswith("| 1,000 | 2.0"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[5:7] == ["2.00", "0.50"]            # render / load, render / PyVista
    assert cells[10:12] == ["1.50", "0.50"]          # MiB / load, MiB / PyVista
    frame = next(line for line in text.splitlines() if line.startswith("| 1,000 | 100"))
    assert "| 0.25 |" in frame                       # 100 ms / 400 ms
    assert "| wgpu-tex | 1.0 | 4 | 100 | 300 | 356 |" in text
    partial = {k: v for k, v in RESULTS.items() if k not in ("per_frame", "batch")}
    assert "## Per frame" not in scale.markdown(partial, args)
    scale.plot(RESULTS, tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 1000


def test_the_torus_models_are_closed_outward_and_of_the_size_asked(tmp_path):
    scale = _scale()
    n = scale.torus_ply(tmp_path / "t.ply", 5000, tube=0.3)
    m = trimesh.load(tmp_path / "t.ply", process=False)
    assert len(m.faces) == n and abs(n - 5000) < 200
    assert m.is_watertight and m.volume > 0
    assert np.isclose(m.volume, 2 * np.pi ** 2 * 1.0 * 0.3 ** 2, rtol=0.02)


def test_the_bounds_table_gives_the_floor_and_the_floor_plus_the_parse():
    scale = _scale()
    row = {**RESULTS["one_shot"][0],
           "inline": {"wall_s": 3.0, "rss_mib": 250.0}, "device": {"wall_s": 0.5, "rss_mib": 110.0},
           "floor": {"wall_s": 0.6, "rss_mib": 180.0}, "import": {"wall_s": 0.3, "rss_mib": 50.0}}
    text = scale.markdown({**RESULTS, "one_shot": [row]},
                          argparse.Namespace(argv=["--sizes", "1"], frames=4))
    line = next(ln for ln in text.splitlines() if ln.startswith("| 1,000 | 110"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    # floor 180 / load 200 = 0.90; floor + parse = 180 + 200 - import 50 = 330, / 200 = 1.65;
    # render 300 / 200
    assert cells[1:8] == ["110", "180", "0.90", "50", "330", "1.65", "1.50"]
    assert cells[8:] == ["250", "1.25", "0.60", "3.00", "3.00"]   # inline MiB, / load, s
    assert "| 1,000 | 110" not in scale.markdown(RESULTS, argparse.Namespace(argv=[], frames=4))


def test_the_measures_table_gives_each_measure_turned_off_against_the_load():
    scale = _scale()
    row = {**RESULTS["one_shot"][0],
           "uncut": {"wall_s": 1.5, "rss_mib": 400.0}, "glibc": {"wall_s": 2.5, "rss_mib": 350.0}}
    text = scale.markdown({**RESULTS, "one_shot": [row]},
                          argparse.Namespace(argv=["--sizes", "1"], frames=4))
    line = next(ln for ln in text.splitlines() if ln.startswith("| 1,000 | 300 | 400"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    # MiB: render 300, uncut 400, glibc 350, each / load 200; s: 2.0, 1.5, 2.5, each / 1.0
    assert cells[1:] == ["300", "400", "350", "1.50", "2.00", "1.75",
                         "2.00", "1.50", "2.50", "2.00", "1.50", "2.50"]
    assert "| 1,000 | 300 | 400" not in scale.markdown(RESULTS, argparse.Namespace(argv=[], frames=4))
