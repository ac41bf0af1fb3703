"""The README's examples work as written: its shell and Python blocks, run in README order
in one empty folder (so a block may use what an earlier one made), with the checkout's
virtual environment. Not run here: the two set-up commands (scripts/demo and scripts/test,
which install and would run this suite) and the commands that open a window (view,
course: tests/test_viewer.py drives the window under Xvfb)."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
NOT_HERE = ("scripts/demo", "scripts/test", ".venv/bin/wgpu-tex view", ".venv/bin/wgpu-tex course",
            ".venv/bin/pip install")   # the extras' install lines: tests/test_packaging.py


def blocks(text: str):
    """(language, code) of every fenced block, in order."""
    return [(m.group(1), m.group(2)) for m in
            re.finditer(r"^```(\w*)\n(.*?)^```", text, flags=re.M | re.S)]


def shell_commands(code: str):
    """The commands of a shell block: continuation lines joined, comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", code)
    out = []
    for line in joined.splitlines():
        line = re.sub(r"\s+#.*$", "", line).strip()
        if line and not line.startswith("#"):
            out.append(line)
    return out


def examples():
    found = []
    for lang, code in blocks(README.read_text()):
        if lang == "sh":
            found += [("sh", c) for c in shell_commands(code)]
        elif lang == "python":
            found.append(("python", code))
    return found


def test_the_readme_has_examples_of_both_kinds():
    kinds = [k for k, _ in examples()]
    assert kinds.count("sh") >= 10 and kinds.count("python") >= 2


def run_examples(folder: Path, venv: Path) -> int:
    """Run every example (but ``NOT_HERE``) in README order in ``folder`` with the virtual
    environment ``venv`` (linked as ``folder/.venv``, on PATH); asserts each succeeds and
    that the files the examples name were made. Returns how many ran."""
    venv_bin = venv / "bin"
    env = {**os.environ, "PATH": f"{venv_bin}{os.pathsep}{os.environ.get('PATH', '')}"}
    (folder / ".venv").symlink_to(venv)      # ".venv/bin/..." as in a checkout
    ran = 0
    for kind, code in examples():
        if kind == "sh" and code.startswith(NOT_HERE):
            continue
        argv = ["bash", "-c", code] if kind == "sh" else [str(venv_bin / "python"), "-c", code]
        res = subprocess.run(argv, cwd=folder, env=env, capture_output=True, text=True,
                             timeout=300)
        assert res.returncode == 0, f"README example failed:\n{code}\n{res.stderr[-2000:]}"
        ran += 1
    for made in ("marble.rgb", "hills.ppm", "torus.ply", "knot.png", "carved.png",
                 "mirror.png", "torus.png", "orbit.png", "depth.npy", "normals.png"):
        assert (folder / made).stat().st_size > 0, made
    return ran


@pytest.mark.gpu
@pytest.mark.slow
def test_every_readme_example_runs_as_written(tmp_path):
    assert run_examples(tmp_path, Path(sys.executable).parent.parent) >= 12
