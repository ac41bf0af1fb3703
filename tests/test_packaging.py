"""The shaders travel with the package: a built wheel contains wgsl/ and renders from a
temporary install; the source checkout (editable install) finds the top-level wgsl/."""
import json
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


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The package built as a wheel (hatchling, from the test extra)."""
    dist = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(dist), str(ROOT)], check=True, timeout=300)
    return next(dist.glob("wgpu_tex-*.whl"))


@pytest.mark.gpu
@pytest.mark.slow
def test_wheel_contains_shaders_and_renders(wheel, tmp_path):
    names = zipfile.ZipFile(wheel).namelist()
    for shader in (ROOT / "wgsl").glob("*.wgsl"):
        assert f"wgpu_tex/wgsl/{shader.name}" in names
    assert "wgpu_tex/py.typed" in names          # type hints are part of the API
    assert "wgpu_tex/data/error_model.json" in names   # the budget mode's measured table
    assert "wgpu_tex/web/executor.js" in names         # the web page's executor
    assert not any(n.startswith("wgpu_tex/bench/") for n in names)   # renamed wgpu_tex/harness
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheel)], check=True, timeout=300)
    code = ("import wgpu_tex, wgpu_tex.gpu.renderer as r, imageio.v3 as iio;"
            f"assert str(r.wgsl_dir()).startswith({str(target)!r}), r.wgsl_dir();"
            "img = wgpu_tex.render('carve', size=32, msaa=1);"
            "assert img.shape == (32, 32, 4) and len(set(map(tuple, img.reshape(-1, 4)))) > 10;"
            "wgpu_tex.export_html('page.html', 'torus', size=32, msaa=1);"
            "assert 'class Executor' in open('page.html').read();"
            "print('ok', wgpu_tex.__file__)")
    env = dict(os.environ, PYTHONPATH=str(target))
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, check=True,
                         capture_output=True, text=True, timeout=300).stdout
    assert out.startswith("ok " + str(target))


def _harness_imports(path: Path) -> set:
    """The ``wgpu_tex.harness`` modules one file imports (at any depth of its code)."""
    import ast
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module == "wgpu_tex.harness":
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("wgpu_tex.harness."):
            found.add(node.module.split(".")[2])
        elif isinstance(node, ast.Import):
            found |= {a.name.split(".")[2] for a in node.names
                      if a.name.startswith("wgpu_tex.harness.")}
    return found


def test_every_harness_module_is_run_by_a_shipped_command():
    """The wheel ships only what a shipped command runs: every module of wgpu_tex/harness is
    imported, directly or through another harness module, from the ``wgpu-tex`` command line
    (wgpu_tex/apps/cli.py); what only bench/ scripts and the tests use lives in bench/."""
    harness = ROOT / "wgpu_tex" / "harness"
    modules = {p.stem for p in harness.glob("*.py") if p.stem != "__init__"}
    reached, todo = set(), _harness_imports(ROOT / "wgpu_tex" / "apps" / "cli.py")
    while todo:
        name = todo.pop()
        if name not in reached and name in modules:
            reached.add(name)
            todo |= _harness_imports(harness / f"{name}.py")
    assert reached == modules, f"no shipped command runs {sorted(modules - reached)}"
    assert not (ROOT / "wgpu_tex" / "bench").exists()          # renamed wgpu_tex/harness
    assert (ROOT / "bench" / "stress_cases.py").is_file()


def test_wheel_leaves_out_the_bench_only_modules(wheel):
    """The wheel holds the harnesses ``wgpu-tex bench`` runs and none of bench/ (the
    scripts, their reports and the stress cases only the tests and bench/stress.py use)."""
    names = zipfile.ZipFile(wheel).namelist()
    for module in ("__init__", "benchmark", "common", "floor", "gl_peer", "peers"):
        assert f"wgpu_tex/harness/{module}.py" in names
    assert not any(n.startswith(("wgpu_tex/bench/", "bench/")) for n in names)
    assert not any(n.endswith("stress_cases.py") or n.endswith("/stress.py") for n in names)


def _requirement_names(requirements) -> set:
    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name
    return {canonicalize_name(Requirement(r).name) for r in requirements}


def test_constraints_pin_versions_the_declared_bounds_allow():
    """constraints.txt (what CI installs) pins every dependency and test-extra package to
    one exact version inside the range pyproject.toml declares."""
    tomllib = pytest.importorskip("tomllib")   # Python 3.11+
    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version, f"constraints.txt: {line!r} is not NAME==VERSION"
            pins[canonicalize_name(name)] = version.strip()
    extras = project["optional-dependencies"]
    for spec in project["dependencies"] + extras["test"]:
        req = Requirement(spec)
        name = canonicalize_name(req.name)
        assert name in pins, f"constraints.txt does not pin {req.name}"
        assert req.specifier.contains(pins[name]), f"{req.name}=={pins[name]} outside {spec}"
    for name in ("wgpu", "rendercanvas"):   # 0.x APIs change between minor versions
        spec = next(s for s in project["dependencies"] if s.startswith(name))
        assert "<" in spec, f"{spec}: no upper bound"
    assert {"window", "qt", "video", "notebook", "bench", "test"} <= set(extras)


@pytest.mark.gpu
@pytest.mark.slow
def test_wheel_in_a_clean_venv_runs_the_documented_commands(wheel, tmp_path, monkeypatch):
    """The wheel installed with only its declared dependencies (at CI's versions, from the
    package index or pip's cache) into a new virtual environment runs every README
    command that needs no window, in an empty folder, without the checkout on the path."""
    from test_readme import run_examples
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    py = venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                    "-c", str(ROOT / "constraints.txt"), str(wheel)], check=True, timeout=600)
    listed = subprocess.run([str(py), "-m", "pip", "list", "--format=json"], check=True,
                            capture_output=True, text=True, timeout=120).stdout
    installed = _requirement_names(p["name"] for p in json.loads(listed))
    for extra in ("glfw", "pytest", "matplotlib", "jupyter-rfb", "imageio-ffmpeg"):
        assert extra not in installed, f"{extra} came with the wheel's own dependencies"
    subprocess.run([str(py), "-m", "pip", "check"], check=True, timeout=120)
    monkeypatch.delenv("PYTHONPATH", raising=False)
    folder = tmp_path / "work"
    folder.mkdir()
    where = subprocess.run([str(py), "-c", "import wgpu_tex; print(wgpu_tex.__file__)"],
                           cwd=folder, check=True, capture_output=True, text=True).stdout
    assert where.startswith(str(venv)), where
    assert run_examples(folder, venv) >= 12


def test_public_api_is_annotated():
    """Every parameter and the return of the public entry points carries a type hint (the
    wheel's py.typed promises them)."""
    import inspect
    import wgpu_tex
    from wgpu_tex.gpu.renderer import Renderer
    for fn in (wgpu_tex.render, wgpu_tex.make_object, wgpu_tex.make_scene, wgpu_tex.show,
               wgpu_tex.view, Renderer.render, Renderer.render_outputs, Renderer.render_to):
        sig = inspect.signature(fn)
        bare = [n for n, p in sig.parameters.items()
                if n != "self" and p.annotation is inspect.Parameter.empty]
        assert not bare, f"{fn.__qualname__}: no type hint on {', '.join(bare)}"
        if fn is not wgpu_tex.view:        # view returns a widget or None, by backend
            assert sig.return_annotation is not inspect.Signature.empty, fn.__qualname__
    for cls in (wgpu_tex.Mesh, wgpu_tex.Texture, wgpu_tex.CameraSpec, wgpu_tex.Light):
        assert all(f.type not in ("tuple", tuple) for f in cls.__dataclass_fields__.values()), cls


def test_pip_refuses_the_wheel_below_the_minimum_python_naming_it(wheel, tmp_path):
    """requires-python is what the pins need (3.11): pip, asked to install for 3.10,
    refuses the wheel and says which Python it requires; for 3.11 it accepts it."""
    def attempt(version):
        return subprocess.run([sys.executable, "-m", "pip", "install", "--dry-run", "--no-deps",
                               "--ignore-installed", "--only-binary=:all:", "--python-version",
                               version, "--target", str(tmp_path / version), str(wheel)],
                              capture_output=True, text=True, timeout=300)
    old = attempt("3.10")
    assert old.returncode != 0
    assert ">=3.11" in old.stdout + old.stderr, old.stderr
    assert attempt("3.11").returncode == 0
