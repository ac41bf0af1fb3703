"""Numerical stress: every case of bench/stress_cases.py within its bound (no NaN/Inf, no sample
outside the texture's domain, error against float64 bounded), hypothesis over the
parametric ones, and GPU faults: a lost device and leaks over many frames.

Measured on lavapipe (llvmpipe, LLVM 15), 32-48 px, msaa 1 (bench/stress_report.md has
every case): carve tc in float32 vs float64 at most 7.0e-8 of the box for translations up
to 1e7 and extents 1e-4..1e4 (bound 1e-5); carve and mirror pixels within 0.0020 (about half
an 8-bit level, lavapipe's filter) of the float64 ray cast, 0.0047 for a random 7x3x5 volume
(bounds 2 and 1.5 levels); translated/scaled and rotated copies within one level of each
other (bounds 2 and 6); torus vertices within 1.5e-7 (R + r) of the float64 grid up to the
device's buffer limits (bound 1e-5); look_at orthonormal to 4.4e-16.
"""
from __future__ import annotations

import gc
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wgpu_tex.api import make_object, make_scene
from wgpu_tex.scene.geometry import unit_normals


def _stress_cases():
    """bench/stress_cases.py (the cases; a benchmark script's module, not in the wheel),
    imported by path: bench/ is not a package."""
    import importlib.util
    path = Path(__file__).resolve().parents[1] / "bench" / "stress_cases.py"
    spec = importlib.util.spec_from_file_location("stress_cases", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod                     # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


stress = _stress_cases()

CASES = stress.cases()
CPU_CASES = [c for c in CASES if not c.gpu]
GPU_CASES = [c for c in CASES if c.gpu]
GPU_FEW = settings(max_examples=4, deadline=None, derandomize=True,
                   suppress_health_check=[HealthCheck.too_slow])
CPU_MANY = settings(max_examples=80, deadline=None, derandomize=True)


def check(res: stress.CaseResult):
    where = f"{res.group}/{res.name}: {res.note}"
    assert res.finite, f"non-finite output in {where}"
    assert res.in_domain, f"sample outside the texture's domain in {where}"
    assert res.mismatched == 0, f"{res.mismatched} pixels of coverage differ in {where}"
    assert res.error <= res.bound, f"error {res.error:.3g} > {res.bound:.3g} ({res.unit}) in {where}"


def test_case_names_are_unique():
    names = [(c.group, c.name) for c in CASES]
    assert len(names) == len(set(names))


@pytest.mark.parametrize("case", CPU_CASES, ids=[f"{c.group}-{c.name}" for c in CPU_CASES])
def test_cpu_case(case):
    check(case.run(None))


@pytest.mark.gpu
@pytest.mark.parametrize("case", GPU_CASES, ids=[f"{c.group}-{c.name}" for c in GPU_CASES])
def test_gpu_case(renderer, case):
    check(case.run(renderer))


# ----------------------------------------------------------------------------- hypothesis

TRANSLATION = st.sampled_from([0.0, 1e3, 1e6, 1e7]) | st.floats(-7.0, 7.0).map(lambda e: 10.0 ** e)
EXTENT = st.floats(-4.0, 4.0).map(lambda e: 10.0 ** e)
SIGNS = st.tuples(*[st.sampled_from([-1.0, 1.0])] * 3)


@CPU_MANY
@given(TRANSLATION, EXTENT, SIGNS)
def test_carve_tc_far_and_small(translation, extent, signs):
    mesh = stress.placed(stress.knot_mesh(), translation, extent)
    mesh.positions *= np.array(signs)
    check(stress.carve_tc_error(mesh))


@pytest.mark.gpu
@GPU_FEW
@given(TRANSLATION, EXTENT)
def test_carved_image_invariant_to_translation_and_scale(renderer, translation, extent):
    check(stress.carve_invariance(renderer, translation, extent))


ANGLE = st.floats(-360.0, 360.0) | st.sampled_from([90.0, -90.0, 180.0, 1e6, -3.3e5])


@pytest.mark.gpu
@GPU_FEW
@given(st.tuples(ANGLE, ANGLE, ANGLE))
def test_mirror_sphere_identical_under_any_rotation(renderer, rotation):
    check(stress.mirror_sphere_rotation(renderer, rotation))


UNIT = st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda v: sum(x * x for x in v) > 1e-6)


@pytest.mark.gpu
@settings(max_examples=6, deadline=None, derandomize=True)
@given(UNIT, st.floats(-30.0, 30.0), st.sampled_from(["normal", "reflect"]))
def test_mirror_any_normal_any_length(renderer, direction, log_length, lookup):
    n = np.asarray(direction) / np.linalg.norm(direction) * 10.0 ** log_length
    check(stress.mirror_constant_normal(renderer, tuple(n), "hypothesis", lookup))


@pytest.mark.gpu
@settings(max_examples=5, deadline=None, derandomize=True)
@given(st.floats(-4.0, 4.0), st.integers(3, 40), st.integers(3, 200))
def test_torus_vertices_on_the_surface(renderer, log_ratio, n_psi, n_phi):
    R = 1.0
    r = R / 10.0 ** log_ratio
    check(stress.torus_surface(renderer, R, r, n_psi, n_phi))


@CPU_MANY
@given(UNIT, st.floats(-1e3, 1e3), st.floats(-14.0, 0.0), UNIT)
def test_look_at_with_nearly_parallel_up(view, along, log_eps, other):
    f = np.asarray(view) / np.linalg.norm(view)
    up = along * f + 10.0 ** log_eps * np.asarray(other)
    check(stress.look_at_error(tuple(f), tuple(up), "hypothesis"))


@CPU_MANY
@given(st.lists(st.tuples(*[st.floats(allow_nan=True, allow_infinity=True, width=32)] * 3),
                min_size=1, max_size=8))
def test_supplied_normals_become_unit_or_zero(normals):
    n = np.asarray(normals, dtype=np.float32)
    u = unit_normals(n).astype(np.float64)
    length = np.linalg.norm(u, axis=1)
    assert np.isfinite(u).all()
    assert np.all((np.abs(length - 1) < 1e-6) | (length == 0))
    good = np.isfinite(n).all(axis=1) & (np.abs(n).max(axis=1) > 0)
    assert np.all(length[good] > 0.5)
    want = n[good].astype(np.float64) / np.abs(n[good]).max(axis=1, keepdims=True)
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    assert np.abs(u[good] - want).max(initial=0.0) < 1e-6


# ----------------------------------------------------------------------------- GPU faults

LOST_SCRIPT = textwrap.dedent("""
    import sys
    from wgpu_tex.apps import cli
    from wgpu_tex import make_object
    from wgpu_tex import make_scene
    from wgpu_tex.errors import GPUError
    from wgpu_tex.gpu.renderer import Renderer, default_renderer
    mode = sys.argv[1]
    if mode == "api":
        r = Renderer()
        scene = make_scene([make_object("carve")], size=16, msaa=1)
        r.render(scene)
        r.device.destroy()
        for _ in range(2):       # the first frame after the loss and any later one
            scene.objects[0].rotation = (10.0, 0.0, 0.0)
            try:
                r.render(scene)
            except GPUError as exc:
                print("GPUError:", exc)
            else:
                print("rendered on a lost device")
    else:                         # the CLI, the device lost between encoding and submit
        from wgpu_tex.gpu import executor
        real = executor.STEPS["readback"]
        def readback(run, p, index):  # the last pass recorded: lose the device before submit
            real(run, p, index)
            run.r.device.destroy()
        executor.STEPS["readback"] = readback
        sys.exit(cli.main(["render", mode, "--size", "16", "--msaa", "1", "-o", sys.argv[2]]))
""")


def _run(args, timeout=120):
    return subprocess.run([sys.executable, "-c", LOST_SCRIPT, *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.gpu
def test_device_lost_is_a_clear_gpu_error_not_a_crash():
    p = _run(["api"])
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 2 and all(ln.startswith("GPUError: GPU device lost") for ln in lines), p.stdout
    assert "Traceback" not in p.stderr


@pytest.mark.gpu
@pytest.mark.parametrize("technique", ["carve", "torus"])
def test_device_lost_mid_render_cli_exits_3_with_one_line(tmp_path, technique):
    p = _run([technique, str(tmp_path / "x.png")])
    assert p.returncode == 3, (p.stdout, p.stderr)
    ours = [ln for ln in p.stderr.splitlines() if ln.startswith("wgpu-tex:")]
    assert len(ours) == 1 and "GPU device lost" in ours[0], p.stderr
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "x.png").exists()


def _object_counts() -> dict:
    import wgpu
    gc.collect()
    return {k: v["count"] for k, v in wgpu.diagnostics.object_counts.get_dict().items()}


def _frame(kind: str, i: int, scene, mesh):
    if kind == "rotate":          # the viewer: one scene, the model turns
        scene.objects[0].rotation = (0.0, 3.6 * i, 0.0)
        return scene
    if kind == "new objects":     # an API loop: a new object (same mesh) each frame
        return make_scene([make_object("carve", mesh, rotate=(0.0, 3.6 * i, 0.0))], size=32, msaa=1)
    # torus parameters change every frame: regenerated geometry each time
    obj = make_object("torus", radii=(1.0, 0.2 + 0.001 * (i % 50)), segments=(12, 24))
    return make_scene([obj], size=32, msaa=1)


@pytest.mark.gpu
@pytest.mark.parametrize("kind", ["rotate", "new objects", "torus regenerated"])
def test_gpu_object_counts_stay_flat(gpu, kind):
    """~100 frames per pattern: after a warm-up of 20 frames no wgpu object type grows
    (counts are process-wide, so other tests' objects only ever disappear meanwhile)."""
    from wgpu_tex.api import builtin_mesh
    from wgpu_tex.gpu.renderer import Renderer
    r = Renderer(gpu)
    mesh = builtin_mesh("sphere")
    scene = make_scene([make_object("carve", mesh)], size=32, msaa=1)
    for i in range(20):
        scene = _frame(kind, i, scene, mesh)
        r.render(scene)
    warm = _object_counts()
    for i in range(20, 100):
        scene = _frame(kind, i, scene, mesh)
        r.render(scene)
    after = _object_counts()
    grown = {k: (warm.get(k, 0), n) for k, n in after.items() if n > warm.get(k, 0)}
    assert not grown, f"wgpu objects grew over 80 frames ({kind}): {grown}"
    assert len(r._objects) <= 1 and len(r._textures) <= 2


@pytest.mark.gpu
def test_float_target_only_with_msaa_1(renderer):
    from wgpu_tex.errors import BadInputError
    from wgpu_tex.gpu.renderer import FLOAT_FORMAT
    obj = make_object("carve", stress.box_mesh())
    img = renderer.render(make_scene([obj], size=8, msaa=1), FLOAT_FORMAT)
    assert img.dtype == np.float32 and img.shape == (8, 8, 4)
    assert np.array_equal(np.round(np.clip(img, 0, 1) * 255).astype(np.uint8),
                          renderer.render(make_scene([obj], size=8, msaa=1)))
    for fmt, msaa in ((FLOAT_FORMAT, 4), ("bgra8unorm-srgb", 1)):
        with pytest.raises(BadInputError, match="msaa 1"):
            renderer.render(make_scene([obj], size=8, msaa=msaa), fmt)


def test_bounds_are_what_the_docstring_promises():
    """Guard against a case silently loosening its bound past the issue's numbers."""
    for c in CASES:
        if c.group == "carve" and c.name.startswith("tc "):
            assert c.run(None).bound <= 1e-5
    assert math.isclose(stress.F32_DOMAIN_SLACK, 2.0 ** -22)
