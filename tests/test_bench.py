"""The benchmark harness runs and gives well-formed results (no timed assertions), the
floor draws the same image as the renderer does with lighting off, and the renderer's
benchmark hooks (GPU timestamps, skip_unchanged=False, the plan cache) leave images as
they were."""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wgpu_tex.harness import benchmark

REPO = Path(__file__).resolve().parents[1]


def _positive(x):
    return isinstance(x, float) and math.isfinite(x) and x > 0


def test_workload_sizes_follow_the_request():
    wl = benchmark.make_workload("torus", 4 * 20 * 20)
    assert wl.triangles == 2 * 20 * 40
    assert wl.positions.shape == (21 * 41, 3) and wl.floor_uv.shape == (21 * 41, 2)
    pos, tri = benchmark.knot_for(10_000)
    assert abs(len(tri) - 10_000) / 10_000 < 0.15
    assert tri.max() < len(pos)


def test_slope_fits_the_upper_half_of_the_curve():
    # a fixed cost dominates the first point; above it t = 0.1 n exactly: exponent 1
    xs = [1, 100, 10_000, 1_000_000]
    assert benchmark._slope(xs, [5.0, 10.0, 1000.0, 1e5]) == pytest.approx(1.0)
    assert benchmark._slope(xs, [5.0, 10.0, 100.0, 1000.0]) == pytest.approx(0.5)
    assert benchmark._slope([1], [1.0]) is None


@pytest.mark.gpu
def test_floor_frame_times_and_png(tmp_path, gpu):
    floor = benchmark.load_floor()
    wl = benchmark.make_workload("carve", 500)
    times = floor.floor_frame_times(wl.positions, wl.normals, wl.index, wl.texels, 32, 1, 3,
                                    warmup=1, device=gpu.device)
    assert len(times) == 3 and all(_positive(t) for t in times)
    img = (np.arange(5 * 7 * 4) % 256).astype(np.uint8).reshape(5, 7, 4)
    floor.write_png(tmp_path / "a.png", img)
    import imageio.v3 as iio
    assert np.array_equal(iio.imread(tmp_path / "a.png"), img)


@pytest.mark.gpu
@pytest.mark.parametrize("technique", ["carve", "torus"])
def test_floor_draws_what_the_bare_renderer_draws(gpu, technique):
    """Same triangles, texture (mip chain), camera: the floor's image equals the
    renderer's with lighting off, so the benchmark compares like with like."""
    floor = benchmark.load_floor()
    wl = benchmark.make_workload(technique, 2000)
    ours = benchmark.Ours(gpu, wl, 64, 1, bare=True)
    fl = benchmark.FloorContender(floor, gpu.device, wl, 64, 1,
                                  ours.renderer.last_camera.view_proj())
    diff = np.abs(ours.image.astype(int) - fl.image.astype(int))
    covered = (ours.image[..., :3] != np.round(np.array([0.1, 0.1, 0.12]) * 255)).any(-1)
    assert 0.05 < covered.mean() < 0.95          # the object is in view, not everywhere
    assert diff.max() <= 2


@pytest.mark.gpu
def test_harness_runs_and_results_are_well_formed(gpu):
    st = benchmark.Settings(techniques=("carve", "torus"), sizes=(32, 48), triangles=(300, 1200),
                            sweep_size=32, target_size=48, warmup=1, min_frames=2, max_frames=2,
                            case_budget_s=0.0, pygfx=benchmark.pygfx_available())
    res = benchmark.run(st, log=lambda *_: None)
    json.loads(json.dumps(res))                    # JSON-clean
    assert res["meta"]["adapter"] == gpu.name and res["meta"]["wgpu"]
    assert "driver" in res["meta"]
    assert len(res["cases"]) == 2 * (2 + 2)
    for c in res["cases"]:
        assert c["frames"] == 2
        for name in ("ours", "floor"):
            r = c["results"][name]
            assert _positive(r["wall_ms"]) and r["wall_p10_ms"] <= r["wall_p90_ms"]
            if res["meta"]["timestamps"]:
                assert _positive(r["gpu_ms"])
        assert _positive(c["ratios"]["ours_vs_floor_wall"])
        assert _positive(c["peak_rss_mb"])
        if st.pygfx:
            assert _positive(c["ratios"]["pygfx_vs_ours_wall"])
        if c["target_case"]:
            assert c["size"] == 48 and _positive(c["ratios"]["bare_vs_floor_wall"])
    for tech, s in res["summary"]["per_technique"].items():
        assert _positive(s["vs_floor"]) and _positive(s["slope_pixels"] + 10)
        assert set(s["meets"]) == {"vs_floor", "vs_pygfx", "growth"}
    assert "carve" in benchmark.table(res) and "ours/floor" in benchmark.table(res)
    md = benchmark.markdown(res).splitlines()
    assert len(md) == 2 + len(res["cases"]) and all(line.count("|") == 12 for line in md)


@pytest.mark.gpu
def test_plot_writes_a_png(tmp_path, gpu):
    st = benchmark.Settings(techniques=("carve",), sizes=(32, 40), triangles=(300, 900),
                            sweep_size=32, warmup=1, min_frames=2, max_frames=2,
                            case_budget_s=0.0, pygfx=False)
    res = benchmark.run(st, log=lambda *_: None)
    benchmark.plot(res, tmp_path / "p.png")
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.gpu
def test_cli_bench_writes_json(tmp_path, gpu):
    from wgpu_tex.apps.cli import main
    out = tmp_path / "b.json"
    assert main(["bench", "--quick", "--techniques", "mirror", "--sizes", "32", "--triangles",
                 "300", "--frames", "2", "--no-pygfx", "--json", str(out), "--rotation", "2"]) == 0
    res = json.loads(out.read_text())
    assert [c["technique"] for c in res["cases"]] == ["mirror", "mirror"]
    rot = res["rotation"][0]
    assert rot["frames"] == 2 and _positive(rot["no_skip_vs_skip"])


@pytest.mark.gpu
def test_timestamps_report_gpu_time_and_change_nothing(gpu, renderer):
    from wgpu_tex.api import make_object, make_scene
    from wgpu_tex.gpu.renderer import Renderer
    if "timestamp-query" not in gpu.device.features:
        assert not gpu.is_lavapipe, "lavapipe offers timestamp-query"
        pytest.skip("no timestamp-query on this adapter")
    timed = Renderer(gpu, timestamps=True)
    for tech in ("carve", "torus"):
        sc = make_scene([make_object(tech)], size=40, msaa=1)
        img = timed.render(sc)
        assert np.array_equal(img, renderer.render(sc))
        assert _positive(timed.last_gpu_passes["draw"])
        assert ("compute" in timed.last_gpu_passes) == (tech == "torus")   # generated once
        timed.render(sc)
        assert set(timed.last_gpu_passes) == {"draw"}
        assert timed.last_gpu_ms == pytest.approx(timed.last_gpu_passes["draw"])
    assert renderer.last_gpu_ms is None                 # off by default


@pytest.mark.gpu
def test_skip_unchanged_off_redoes_the_frame_work(gpu, renderer):
    from wgpu_tex.api import make_object, make_scene
    from wgpu_tex.gpu.renderer import Renderer
    r = Renderer(gpu, skip_unchanged=False)
    obj = make_object("torus")
    sc = make_scene([obj], size=32, msaa=1)
    first = r.render(sc)
    r.counters.clear()
    again = r.render(sc)
    assert np.array_equal(first, again) and np.array_equal(again, renderer.render(sc))
    c = r.counters
    assert c["texture_uploads"] == 1 and c["compute_passes"] == 1 and c["plans_compiled"] == 1
    assert c["uniform_writes"] == 2 and c["pipelines_created"] == 0


@pytest.mark.gpu
def test_plan_is_compiled_once_per_scene_structure(gpu):
    from wgpu_tex.api import make_object, make_scene
    from wgpu_tex.gpu.renderer import Renderer
    r = Renderer(gpu)
    a, b = make_object("carve"), make_object("mirror")
    sc = make_scene([a, b], size=24, msaa=1)
    r.render(sc)
    p1 = r.last_plan
    a.rotation = (0.0, 30.0, 0.0)
    r.render(sc)
    assert r.counters["plans_compiled"] == 1 and r.last_plan is p1
    b.visible = False
    r.render(sc)
    assert r.counters["plans_compiled"] == 2
    assert "draw:1:mirror" in r.last_plan.culled and "draw:1:mirror" not in p1.culled


@pytest.mark.gpu
def test_floor_script_writes_the_png(tmp_path):
    out = tmp_path / "f.png"
    subprocess.run([sys.executable, str(REPO / "wgpu_tex" / "harness" / "floor.py"), "--technique", "torus",
                    "--size", "48", "--msaa", "1", "--png", str(out)], check=True, cwd=REPO)
    import imageio.v3 as iio
    img = iio.imread(out)
    assert img.shape == (48, 48, 4)
    assert (img[0, 0, :3] == np.round(np.array([0.1, 0.1, 0.12]) * 255)).all()  # corner: clear
    assert (img[24, 12, :3] != img[0, 0, :3]).any()                             # the ring
    assert (img[24, 24, :3] == img[0, 0, :3]).all()                             # its hole


REPO = Path(__file__).resolve().parent.parent


def _bench_script(name):
    """bench/NAME.py imported as a module (the scripts are not a package)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(f"bench_{name}", REPO / "bench" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod                     # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.gpu
def test_time_vs_error_ladder_each_knob_lowers_the_torus_error(tmp_path):
    """time_vs_error --quick on the torus: the knob ladder (TIME_VS_ERROR.md's "which knob
    bought what") lowers the interior RMS at every step at 128 and 256 px, the default
    stays within 2/255, the interleaved A/B timing is relative to the previous default,
    and the .md the doc quotes has the table."""
    tve = _bench_script("time_vs_error")
    out = tmp_path / "tve"
    assert tve.main(["--quick", "--only", "torus", "--frames", "1", "--out", str(out)]) == 0
    summary = json.loads(out.with_suffix(".json").read_text())["summary"]
    ladder = summary["ab"]["torus ladder"]
    assert sorted(ladder) == ["128", "256"]
    for size, steps in ladder.items():
        assert steps[0]["label"].startswith("previous default") and steps[0]["ratio"] == 1.0
        rms = [s["rms"] for s in steps[:-1]]                 # the knobs, added one by one
        assert all(a > b for a, b in zip(rms, rms[1:])), (size, rms)
        assert steps[-1]["label"].startswith("default") and steps[-1]["rms"] < 2.0
        assert all(s["gpu_ms"] > 0 for s in steps)
    md = out.with_suffix(".md").read_text()
    assert "## Which knob bought what (torus)" in md and "| + 2 footprint taps |" in md


@pytest.mark.gpu
def test_mesh_error_measures_the_knobs_against_one_truth(gpu):
    """mesh_error on the knot at 48 px (4x4 truth): the mirror's error falls with
    supersampling (its shading rate), the footprint taps lower carve's texture error, the
    knobs' GPU times are relative to the default's, and the markdown has one row per model
    and size in each table."""
    me = _bench_script("mesh_error")
    from wgpu_tex.gpu.renderer import Renderer
    timed = Renderer(gpu, timestamps=True)
    rows = [me.measure(timed, "builtin:knot", tech, 48, samples=4) for tech in ("carve", "mirror")]
    carve, mirror = rows
    assert mirror["rms_ssaa4"] < mirror["rms_ssaa2"] < mirror["rms"]
    assert carve["rms_taps=2"] > 0 and carve["rms_unlit_taps=2"] < carve["rms_unlit"]
    for r in rows:
        assert r["gpu_vs_default"]["default"] == 1.0 and r["gpu_ms"]["ssaa2"] > 0
    assert set(mirror["rms_by_bias"]) == set(me.MIRROR_BIASES)
    md = me.markdown(rows, {"adapter": "a", "rotate": me.ROTATE, "samples": 4,
                            "timing_rounds_frames": me.TIMING, "load_average": [0.0]})
    assert md.count("| knot (built-in) | 48 |") == 4


@pytest.mark.gpu
def test_batch_bench_parts_run_and_report(tmp_path):
    """bench/batch.py's per-image part and its worker-memory part on a tiny batch give
    well-formed figures, and its markdown summary shows them (no timing judged)."""
    sys.path.insert(0, str(REPO / "bench"))
    try:
        import batch as bench_batch
    finally:
        sys.path.pop(0)
    per = bench_batch.in_process(1, 32, None, tmp_path, 1, log=lambda *a: None)
    assert set(per) == set(bench_batch.TECHNIQUES)
    for p in per.values():
        assert _positive(float(p["batch_with_png_ms"])) and p["floor_covered_px_differing"] <= 2
        assert _positive(float(p["batch_with_png_over_floor_frame_then_png"]))
    res = {"adapter": "x", "cpus": 2, "jobs": 3, "size": 32, "msaa": 4, "model": "built-in",
           "load_average_start": None, "per_image_ms": per,
           "target": {"limit": 1.15, "met": True}, "seconds": {"separate": 3.0, "batch": 1.0},
           "executors_s_per_image": {"separate": 1.0, "batch": 0.33},
           "identical_to_separate": {"batch": True}}
    pytest.importorskip("distributed")
    (tmp_path / "mem").mkdir()
    mem = res["worker_memory"] = bench_batch.worker_memory(12, tmp_path, sample_every=4,
                                                           size=16, log=lambda *a: None)
    assert len(os.listdir(tmp_path / "mem")) == 24           # 12 images, 12 float arrays
    assert sorted(mem["rss_mib"]) == ["worker 0", "worker 1"]
    assert all(len(v) == 3 and all(x > 10 for x in v) for v in mem["rss_mib"].values())
    md = bench_batch.markdown(res)
    assert "| carve |" in md and "Worker memory" in md and "worker 1:" in md
