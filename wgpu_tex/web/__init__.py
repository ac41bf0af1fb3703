"""The web export: one self-contained HTML page that replays a frame's plan in the
browser's WebGPU (``page``: the HTML; ``executor.js``: the hand-written executor)."""
