"""The public API type-checks: ``mypy --strict`` as configured in pyproject.toml
([tool.mypy]: wgpu_tex/__init__.py, api.py, display.py and examples/typing_check.py) passes,
and a wrong use of it (``.depth`` on the ndarray ``render`` returns without ``outputs``)
is reported, so the check can fail."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import need_module

ROOT = Path(__file__).resolve().parents[1]


def _mypy(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    need_module("mypy")
    env = {k: v for k, v in os.environ.items() if k != "MYPYPATH"}
    return subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental",
                           "--config-file", str(ROOT / "pyproject.toml"), *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_public_modules_and_the_typing_example_pass_mypy_strict():
    res = _mypy()
    assert res.returncode == 0, res.stdout + res.stderr
    assert "Success: no issues found in 4 source files" in res.stdout, res.stdout


WRONG = '''
import numpy as np
import wgpu_tex

depth = wgpu_tex.render("carve").depth                        # an ndarray: no .depth
image: np.ndarray = wgpu_tex.render("carve", outputs=["depth"])  # a RenderResult
nothing: int = wgpu_tex.show(wgpu_tex.render("carve"))        # show returns None
res = wgpu_tex.render("carve", outputs=("color", "depth"))
reveal_type(res)
reveal_type(res.depth)
reveal_type(wgpu_tex.render("carve", size=8))
reveal_type(wgpu_tex.Renderer)                                 # the lazy export
'''


@pytest.mark.slow
def test_a_wrong_use_of_the_api_is_reported(tmp_path):
    path = tmp_path / "wrong.py"
    path.write_text(WRONG)
    res = _mypy(str(path))
    out = res.stdout
    assert res.returncode == 1, out + res.stderr
    line5 = next((ln for ln in out.splitlines() if "wrong.py:5: error:" in ln), "")
    assert '"ndarray' in line5 and 'has no attribute "depth"' in line5, out
    assert "wrong.py:6: error: Incompatible types in assignment (expression has type " \
           '"RenderResult"' in out, out
    assert 'wrong.py:7: error: "show" does not return a value' in out, out
    assert 'wrong.py:9: note: Revealed type is "wgpu_tex.api.RenderResult"' in out, out
    assert 'wrong.py:10: note: Revealed type is "numpy.ndarray' in out, out
    assert 'wrong.py:11: note: Revealed type is "numpy.ndarray' in out, out
    assert "wrong.py:12: note: Revealed type is \"def (" in out, out
    assert "-> wgpu_tex.gpu.renderer.Renderer\"" in out, out
    assert "Found 4 errors in 1 file" in out, out          # line 7: two
