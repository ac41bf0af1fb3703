"""Every command's options explain themselves: each has help text, and a default the help
states is the default the parser uses (and a non-trivial default is stated); -q and -v."""
import argparse
import re
import subprocess
import sys

import pytest

from wgpu_tex.apps import cli


def _subparsers():
    p = cli.build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return p, sub.choices


def _shown(value) -> set:
    """The ways a help text may write ``value``: 512 for (512, 512), 0.1,0.1,0.12, ..."""
    def num(x):
        return f"{x:g}" if isinstance(x, float) else str(x)
    if isinstance(value, (tuple, list)):
        parts = [num(v) for v in value]
        out = {",".join(parts), " ".join(parts), "x".join(parts)}
        if len(set(parts)) == 1:
            out.add(parts[0])
        return out
    return {num(value), f"{value}/"}


def _actions():
    top, subs = _subparsers()
    yield "wgpu-tex", top
    yield from subs.items()


@pytest.mark.parametrize("name", [n for n, _ in _actions()])
def test_every_option_has_help_and_states_its_default_truly(name):
    parser = dict(_actions())[name]
    for act in parser._actions:
        if isinstance(act, (argparse._HelpAction, argparse._VersionAction,
                            argparse._SubParsersAction)):
            continue
        label = f"{name} {'/'.join(act.option_strings) or act.dest}"
        assert act.help and act.help != argparse.SUPPRESS, f"{label} has no help"
        used = parser.get_default(act.dest)
        m = re.search(r"\(default:? ([^);:]*)", act.help)
        if m and used not in (None, False):
            stated = m.group(1).strip()
            assert any(stated.startswith(s) for s in _shown(used)), \
                f"{label}: help says default {stated!r}, the parser uses {used!r}"
        if used not in (None, False, 0) and not isinstance(act, argparse._CountAction):
            assert "default" in act.help, f"{label}: default {used!r} is not stated"


def test_scene_states_its_own_default_size():
    _, subs = _subparsers()
    size = next(a for a in subs["scene"]._actions if a.dest == "size")
    assert subs["scene"].get_default("size") == (1024, 400) and "1024x400" in size.help


def test_quiet_prints_nothing_and_verbose_shows_wgpus_log(tmp_path):
    base = [sys.executable, "-m", "wgpu_tex"]
    args = ["render", "carve", "--size", "8", "--msaa", "1", "-o", str(tmp_path / "x.png")]
    quiet = subprocess.run(base + ["-q"] + args, capture_output=True, text=True, timeout=120)
    assert quiet.returncode == 0 and quiet.stdout == ""
    loud = subprocess.run(base + ["-vv"] + args, capture_output=True, text=True, timeout=120)
    assert loud.returncode == 0 and "wgpu: INFO" in loud.stderr and "wrote" in loud.stdout
