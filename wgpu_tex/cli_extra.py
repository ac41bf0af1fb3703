"""Subcommands that live in their own modules (export-torus, view, course, turntable,
bench): each such module defines ``add_commands(sub, add_common, add_technique_options)``."""
from __future__ import annotations

import importlib

MODULES = ("wgpu_tex.export", "wgpu_tex.turntable", "wgpu_tex.window", "wgpu_tex.benchmark")


def register(sub, add_common, add_technique_options):
    for name in MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        mod.add_commands(sub, add_common, add_technique_options)
