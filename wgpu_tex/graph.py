"""The render graph: passes that declare what they read and write, compiled to a plan.

Plain data, no wgpu calls. ``compile_graph`` walks back from the requested outputs, keeps
only the passes something downstream reads, drops passes whose ``needed`` flag is false,
orders the rest so every writer runs before its readers, and validates that every read
resource has a writer. The resulting :class:`Plan` says what runs and what was culled
(and why), so tests and ``--explain`` can show it.
"""
from __future__ import annotations

from dataclasses import dataclass, field


class GraphError(ValueError):
    """A graph that cannot be compiled: a read with no writer, a cycle, an unknown output."""


@dataclass(frozen=True)
class Pass:
    """One unit of GPU work.

    ``kind`` is what the renderer encodes it as: "upload", "compute", "draw", "resolve",
    "readback". ``technique`` names the technique the pass belongs to (None for shared
    passes); ``needed`` is false when the scene does not need it. ``params`` is free-form
    plain data for the renderer (object index, resource names)."""

    name: str
    kind: str
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()
    technique: str | None = None
    needed: bool = True
    params: dict = field(default_factory=dict, compare=False, hash=False)


@dataclass
class Plan:
    """A compiled graph: ``order`` is the passes to run, ``culled`` maps every dropped
    pass name to the reason."""

    order: list[Pass]
    culled: dict[str, str]
    outputs: tuple[str, ...]

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.order]

    def explain(self) -> str:
        lines = [f"outputs: {', '.join(self.outputs)}", "run:"]
        for i, p in enumerate(self.order):
            r = ", ".join(p.reads) or "-"
            w = ", ".join(p.writes) or "-"
            lines.append(f"  {i + 1:2d}. {p.name:<24} [{p.kind}] reads {r}; writes {w}")
        lines.append("culled:" if self.culled else "culled: none")
        for name, why in self.culled.items():
            lines.append(f"  - {name}: {why}")
        return "\n".join(lines)


def compile_graph(passes: list[Pass], outputs: tuple[str, ...] | list[str]) -> Plan:
    """Cull, order and validate ``passes`` for the requested ``outputs``."""
    outputs = tuple(outputs)
    names = [p.name for p in passes]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise GraphError(f"pass names must be unique; repeated: {', '.join(sorted(dup))}")

    culled: dict[str, str] = {}
    live = []
    for p in passes:
        if p.needed:
            live.append(p)
        else:
            culled[p.name] = "not needed by the scene"

    writers: dict[str, list[Pass]] = {}
    for p in live:
        for r in p.writes:
            writers.setdefault(r, []).append(p)

    for out in outputs:
        if out not in writers:
            raise GraphError(f"requested output {out!r} is written by no pass")

    # Walk back from the outputs.
    keep: set[str] = set()
    stack = list(outputs)
    seen_res: set[str] = set()
    while stack:
        res = stack.pop()
        if res in seen_res:
            continue
        seen_res.add(res)
        for w in writers.get(res, []):
            if w.name not in keep:
                keep.add(w.name)
                for r in w.reads:
                    if r not in writers:
                        raise GraphError(
                            f"pass {w.name!r} reads {r!r}, which no pass writes")
                    stack.append(r)
    for p in live:
        if p.name not in keep:
            culled[p.name] = "no requested output depends on it"

    # Order: a pass runs after every writer of what it reads; among writers of one
    # resource (read-modify-write chains such as several draws into one target) the
    # declaration order is kept.
    kept = [p for p in live if p.name in keep]
    index = {p.name: i for i, p in enumerate(kept)}
    deps: dict[str, set[str]] = {p.name: set() for p in kept}
    for p in kept:
        for r in p.reads:
            for w in writers[r]:
                if w.name in keep and w.name != p.name and (
                        r not in p.writes or index[w.name] < index[p.name]):
                    deps[p.name].add(w.name)
        for r in p.writes:
            for w in writers[r]:
                if w.name in keep and index[w.name] < index[p.name]:
                    deps[p.name].add(w.name)
    order: list[Pass] = []
    done: set[str] = set()
    pending = list(kept)
    while pending:
        ready = [p for p in pending if deps[p.name] <= done]
        if not ready:
            cyc = ", ".join(p.name for p in pending)
            raise GraphError(f"the graph has a cycle among: {cyc}")
        p = ready[0]
        order.append(p)
        done.add(p.name)
        pending.remove(p)
    return Plan(order=order, culled=culled, outputs=outputs)
