"""Sphinx configuration of the wgpu_tex documentation site (scripts/docs builds it)."""
from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))        # the checkout's package, editable install or not
os.environ.setdefault("WGPU_TEX_NO_WARMUP", "1")   # no start-up pre-parse thread in the build

project = "wgpu_tex"
author = "wgpu_tex contributors"
copyright = "2026, wgpu_tex contributors"
release = version = "0.1.0"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "README.md", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5",
                    "sg_execution_times.rst"]

# MyST: ::: fences, {attrs} on images, anchors for ## and ### headings
myst_enable_extensions = ["colon_fence", "attrs_inline", "deflist"]
myst_heading_anchors = 3
suppress_warnings = ["myst.xref_ambiguous"]

# autodoc: the public API, signatures without the type noise, hints in the description
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented"
autodoc_default_options = {"members": False, "undoc-members": False}
autodoc_preserve_defaults = True
napoleon_google_docstring = False
napoleon_numpy_docstring = True
add_module_names = False

# the gallery: every examples/*.py but typing_check.py (the mypy check of tests/test_typing.py)
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/",            # execute every example
    "ignore_pattern": r"typing_check\.py|__init__\.py",
    "within_subsection_order": "FileNameSortKey",
    "image_scrapers": ("matplotlib",),
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "show_memory": False,
    "min_reported_time": 1e9,           # no "total running time" noise
    "write_computation_times": False,
    "plot_gallery": "True",
    # tests/test_docs.py: run every example even when an earlier build ran it unchanged
    "run_stale_examples": bool(os.environ.get("WGPU_TEX_DOCS_RERUN")),
    "matplotlib_animations": False,
}

html_theme = "furo"
html_title = "wgpu_tex"
html_static_path: list[str] = []
html_show_sourcelink = False
html_copy_source = False
pygments_style = "sphinx"
