"""The render graph's passes and its compiler: cull, order, validate, into a plan.

Plain data, no wgpu calls. ``compile_graph`` walks back from the requested outputs, keeps
only the passes something downstream reads, drops passes whose ``needed`` flag is false,
orders the rest so every writer runs before its readers, and validates that every read
resource has a writer and that one name means one resource. The resulting :class:`Plan`
says what runs, in which order, and what was culled (and why), so tests and
``--explain`` can show it; the GPU executor (``wgpu_tex.gpu.executor``) runs it exactly
as compiled.
"""
from __future__ import annotations

from dataclasses import dataclass

from wgpu_tex.graph.resources import describe, name_of


class GraphError(ValueError):
    """A graph that cannot be compiled: a read with no writer, a cycle, an unknown output."""


@dataclass(frozen=True)
class Pass:
    """One unit of GPU work, executed by the step its ``kind`` names.

    Kinds (``wgpu_tex.gpu.executor`` has one step each): "make-texture" (a technique's
    built-in default texture), "upload-texture", "generate-texture" (a compute shader
    writes an object's texture), "mip-chain" (compute passes make the levels of a texture
    from its level 0), "upload-mesh", "compute" (a technique's
    compute stage writes an object's geometry), "frame-uniforms", "draw" (one object into
    the colour and depth attachments), "clear", "resolve" (MSAA to single-sample),
    "readback" (colour to the host); selective shading's "reshade-mark", "reshade-draw"
    and "reshade-composite" (``wgpu_tex.graph.reshade``). ``reads`` and ``writes`` are typed resources
    (``wgpu_tex.graph.resources``); ``subject`` is what the pass works on: a scene
    object's index, or a default texture's name. ``needed`` is false when the scene does
    not need it (a hidden object). Hashable, so plans can be cached by their passes."""

    name: str
    kind: str
    reads: tuple = ()
    writes: tuple = ()
    needed: bool = True
    subject: object = None


@dataclass
class Plan:
    """A compiled graph: ``order`` is the passes to run, ``culled`` maps every dropped
    pass name to the reason."""

    order: list[Pass]
    culled: dict[str, str]
    outputs: tuple

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.order]

    def kinds(self) -> list[str]:
        return [p.kind for p in self.order]

    def find(self, kind: str) -> list[Pass]:
        """The passes of ``kind``, in execution order."""
        return [p for p in self.order if p.kind == kind]

    def explain(self) -> str:
        lines = [f"outputs: {', '.join(map(describe, self.outputs))}", "run:"]
        for i, p in enumerate(self.order):
            r = ", ".join(map(describe, p.reads)) or "-"
            w = ", ".join(map(describe, p.writes)) or "-"
            lines.append(f"  {i + 1:2d}. {p.name:<24} [{p.kind}]")
            lines.append(f"      reads  {r}")
            lines.append(f"      writes {w}")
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
    typed: dict[str, object] = {}
    for p in passes:
        for res in p.reads + p.writes:
            other = typed.setdefault(name_of(res), res)
            if other != res:
                raise GraphError(f"pass {p.name!r} uses {describe(res)}, but another pass "
                                 f"uses the name for {describe(other)}")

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
            raise GraphError(f"requested output {describe(out)!r} is written by no pass")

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
                            f"pass {w.name!r} reads {describe(r)!r}, which no pass writes")
                    stack.append(r)
    for p in live:
        if p.name not in keep:
            culled[p.name] = "no requested output depends on it"

    # Order: a pass runs after every writer of what it reads that is declared before it
    # (after every writer when none is); among writers of one resource
    # (read-modify-write chains such as several draws into one target) the declaration
    # order is kept.
    kept = [p for p in live if p.name in keep]
    index = {p.name: i for i, p in enumerate(kept)}
    deps: dict[str, set[str]] = {p.name: set() for p in kept}
    for p in kept:
        for r in p.reads:
            earlier = _declared_before(writers[r], keep, index, p)
            for w in writers[r]:
                if w.name in keep and w.name != p.name and (
                        r not in p.writes or index[w.name] < index[p.name]) and (
                        w in earlier or not earlier):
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


def _declared_before(ws, keep, index, p) -> list:
    """The kept writers of a resource declared before reader ``p``: a reader runs after
    those (a later writer changes the resource after it was read, as a pass refining
    the colour after another pass looked at it); with none declared before, after all."""
    return [w for w in ws if w.name in keep and index[w.name] < index[p.name]]
