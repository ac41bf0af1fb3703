"""The shaders travel with the package: a built wheel contains wgsl/ and renders from a
temporary install; the source checkout (editable install) finds the top-level wgsl/."""
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_source_checkout_uses_top_level_wgsl():
    from wgpu_tex.gpu.renderer import wgsl_dir
    assert wgsl_dir() == ROOT / "wgsl"


def test_editable_install_imports_the_checkout_and_finds_wgsl():
    """The README's setup installs the package editable: a fresh interpreter outside the
    checkout (no PYTHONPATH) imports it from here and finds the top-level wgsl/."""
    from importlib import metadata
    try:
        metadata.distribution("wgpu-tex")
    except metadata.PackageNotFoundError:
        if os.environ.get("CI"):
            raise
        pytest.skip("wgpu-tex is not installed in this environment (run scripts/setup.sh)")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    code = ("import wgpu_tex, wgpu_tex.gpu.renderer as r; print(wgpu_tex.__file__); "
            "print(r.wgsl_dir()); print(r.shader_source('carve.wgsl')[1])")
    out = subprocess.run([sys.executable, "-c", code], cwd="/", env=env, check=True,
                         capture_output=True, text=True, timeout=120).stdout.split()
    assert out[0] == str(ROOT / "wgpu_tex" / "__init__.py")
    assert out[1] == str(ROOT / "wgsl") and int(out[2]) > 10


@pytest.mark.gpu
@pytest.mark.slow
def test_wheel_contains_shaders_and_renders(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(tmp_path / "dist"), str(ROOT)], check=True, timeout=300)
    wheel = next((tmp_path / "dist").glob("wgpu_tex-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    for shader in (ROOT / "wgsl").glob("*.wgsl"):
        assert f"wgpu_tex/wgsl/{shader.name}" in names
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheel)], check=True, timeout=300)
    code = ("import wgpu_tex, wgpu_tex.gpu.renderer as r, imageio.v3 as iio;"
            f"assert str(r.wgsl_dir()).startswith({str(target)!r}), r.wgsl_dir();"
            "img = wgpu_tex.render('carve', size=32, msaa=1);"
            "assert img.shape == (32, 32, 4) and len(set(map(tuple, img.reshape(-1, 4)))) > 10;"
            "print('ok', wgpu_tex.__file__)")
    env = dict(os.environ, PYTHONPATH=str(target))
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, check=True,
                         capture_output=True, text=True, timeout=300).stdout
    assert out.startswith("ok " + str(target))
