"""Parsers of option values (argparse types): numbers, tuples of numbers, ranges, sizes,
colours, seeds. Shared by the command line and by the techniques' option declarations,
so a technique never imports the command line. Each raises argparse's
ArgumentTypeError with what was expected."""
from __future__ import annotations

import argparse
import math


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def numbers(count: int, what: str):
    """An argparse type: ``count`` finite comma-separated numbers (``what`` names them)."""
    def parse(text: str):
        parts = text.split(",")
        if len(parts) != count:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return tuple(_finite(p) for p in parts)
    parse.__name__ = f"{count} numbers"
    return parse


triple = numbers(3, "three comma-separated numbers")   # nan and inf refused
pair = numbers(2, "two comma-separated numbers")


MAX_ANGLE = 1e6   # degrees; beyond this float64 has no fraction of a degree left to spend


def angles(text: str):
    """--rotate: three finite angles in degrees, each within +-MAX_ANGLE."""
    out = triple(text)
    if any(abs(a) > MAX_ANGLE for a in out):
        raise argparse.ArgumentTypeError(f"angles must be within +-{MAX_ANGLE:g} degrees, "
                                         f"got {text!r}")
    return out


def colour(text: str):
    """R,G,B with each value in [0, 1]."""
    out = triple(text)
    if not all(0.0 <= c <= 1.0 for c in out):
        raise argparse.ArgumentTypeError(f"colour values must be in [0, 1], got {text!r}")
    return out


def in_range(lo: float, hi: float, open_lo: bool = True, open_hi: bool = True):
    """An argparse type: a finite float in the interval (lo, hi) (ends open or closed)."""
    def parse(text: str) -> float:
        v = _finite(text)
        if (v <= lo if open_lo else v < lo) or (v >= hi if open_hi else v > hi):
            raise argparse.ArgumentTypeError(
                f"must be in {'(' if open_lo else '['}{lo:g}, {hi:g}{')' if open_hi else ']'}, "
                f"got {text!r}")
        return v
    parse.__name__ = "number"
    return parse


def _whole(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def positive_int(text: str) -> int:
    v = _whole(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return v


def seed_arg(text: str) -> int:
    """A random seed: a whole number in [0, 2**63)."""
    v = _whole(text)
    if not 0 <= v < 2 ** 63:
        raise argparse.ArgumentTypeError(f"must be in [0, 2**63), got {text!r}")
    return v


fov_degrees = in_range(0.0, 180.0)
zoom_factor = in_range(1e-3, 1e3, open_lo=False, open_hi=False)


def size_arg(text: str):
    try:
        if "x" in text:
            w, h = text.lower().split("x")
            size = (int(w), int(h))
        else:
            size = (int(text), int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size is W or WxH in pixels, got {text!r}") from None
    if min(size) < 1:
        raise argparse.ArgumentTypeError(f"size must be at least 1 pixel, got {text!r}")
    return size
