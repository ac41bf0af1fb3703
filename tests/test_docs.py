"""The documentation site builds (what scripts/docs runs: Sphinx, warnings as errors), its
gallery runs every examples/*.py (but typing_check.py) on the GPU and shows an image for
each, the API reference holds the docstrings, and the pages work offline (no script or
style sheet from the network). One build for the module, into a temporary folder; the
gallery's examples render at 256 px or less, so it takes about half a minute on lavapipe."""
import html
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import need_module

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted(p for p in (ROOT / "examples").glob("*.py") if p.name != "typing_check.py")


@pytest.fixture(scope="module")
def site(tmp_path_factory, gpu):
    """The built site's folder, and the build's output."""
    for module in ("sphinx", "sphinx_gallery", "myst_parser", "furo"):
        need_module(module, "the docs extra, in the test extra")
    out = tmp_path_factory.mktemp("docs")
    env = {**os.environ, "WGPU_TEX_DOCS_RERUN": "1", "MPLBACKEND": "agg"}
    res = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q",
                          "-b", "html", "-d", str(out / "doctrees"), str(ROOT / "docs"),
                          str(out / "html")], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=900)
    return out / "html", res


def text_of(page: Path) -> str:
    """A page's text: tags dropped, entities decoded, typographic quotes made plain,
    whitespace collapsed."""
    raw = html.unescape(re.sub(r"<[^>]+>", "", page.read_text(encoding="utf-8")))
    for fancy, ascii_ in (("\u2018", "'"), ("\u2019", "'"), ("\u201c", '"'), ("\u201d", '"'),
                          ("\u2013", "--"), ("\u2014", "---"), ("\u2026", "...")):
        raw = raw.replace(fancy, ascii_)
    return " ".join(raw.split())


def plain(docstring_line: str) -> str:
    """The start of a docstring line as the page shows it: up to its first role
    (:func:`x` is shown as a link, x()), with ``code`` bare."""
    line = re.split(r":\w+:`", docstring_line)[0]
    return " ".join(line.replace("``", "").split())


@pytest.mark.gpu
@pytest.mark.slow
def test_the_site_builds_without_warnings(site):
    folder, res = site
    assert res.returncode == 0, f"the docs build failed:\n{res.stdout[-3000:]}\n{res.stderr[-5000:]}"
    assert "WARNING" not in res.stderr and "ERROR" not in res.stderr, res.stderr[-5000:]
    for page in ("index", "getting_started", "techniques/carve", "techniques/mirror",
                 "techniques/torus", "techniques/uv", "own_model", "batch", "viewer",
                 "accuracy", "internals", "api", "auto_examples/index", "bench/README",
                 "bench/TIME_VS_ERROR"):
        assert (folder / f"{page}.html").is_file(), page


@pytest.mark.gpu
@pytest.mark.slow
def test_every_gallery_example_made_an_image(site):
    folder, res = site
    assert res.returncode == 0, res.stderr[-5000:]
    assert len(EXAMPLES) >= 4
    names = " ".join(p.stem for p in EXAMPLES)
    for technique in ("carve", "mirror", "torus", "uv"):   # one example per technique at least
        assert re.search(rf"\b{technique}_", names), technique
    for example in EXAMPLES:
        images = sorted((folder / "_images").glob(f"sphx_glr_{example.stem}_[0-9][0-9][0-9].png"))
        assert images, f"{example.name} showed no image"
        assert all(p.stat().st_size > 1000 for p in images), images
        page = (folder / "auto_examples" / f"{example.stem}.html").read_text(encoding="utf-8")
        assert images[0].name in page, f"{example.stem}.html does not show {images[0].name}"


@pytest.mark.gpu
@pytest.mark.slow
def test_the_api_reference_holds_the_docstrings(site):
    folder, res = site
    assert res.returncode == 0, res.stderr[-5000:]
    import wgpu_tex
    from wgpu_tex import techniques
    page = text_of(folder / "api.html")
    for obj in (wgpu_tex.render, wgpu_tex.make_object, wgpu_tex.make_scene, wgpu_tex.batch,
                wgpu_tex.show, wgpu_tex.view, wgpu_tex.Light, wgpu_tex.CameraSpec,
                wgpu_tex.Mesh, techniques.Option, techniques.register):
        first = plain(obj.__doc__.strip().splitlines()[0])
        assert len(first) >= 20 and first in page, f"{obj.__qualname__}: {first!r} is not on the API page"
    for line in wgpu_tex.render.__doc__.splitlines():     # render's docstring, all of it
        chunk = plain(line)
        if len(chunk) >= 20:
            assert chunk in page, f"render: {chunk!r} is not on the API page"
    raw = (folder / "api.html").read_text(encoding="utf-8")
    for anchor in ("wgpu_tex.render", "wgpu_tex.Renderer", "wgpu_tex.api.SceneSettings",
                   "wgpu_tex.techniques.Technique", "wgpu_tex.techniques.TextureSlot"):
        assert f'id="{anchor}"' in raw, anchor


@pytest.mark.gpu
@pytest.mark.slow
def test_the_site_works_offline(site):
    """Browsable via file://: every script, style sheet and image is a local file."""
    folder, res = site
    assert res.returncode == 0, res.stderr[-5000:]
    pages = list(folder.rglob("*.html"))
    assert len(pages) > 15
    for page in pages:
        raw = page.read_text(encoding="utf-8")
        remote = re.findall(r'<(?:script|link|img)\b[^>]*(?:src|href)="(?:https?:)?//[^"]+"', raw)
        assert not remote, f"{page.relative_to(folder)} loads {remote[:3]}"
        for ref in re.findall(r'(?:src|href)="([^"#?:]+)[^"]*"', raw):
            if ref.endswith((".html", ".css", ".js", ".png", ".gif", ".svg")):
                assert (page.parent / ref).resolve().is_file(), f"{page.name}: {ref} is missing"
