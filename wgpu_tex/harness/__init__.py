"""The harnesses the ``wgpu-tex bench`` command runs (not the library): frame time against a
minimal wgpu-py program (the floor) and pygfx (``benchmark``), the same scenes drawn by other
renderers (``peers``, ``gl_peer``), and what both share (``common``). The scripts in the
top-level ``bench/`` folder import them too; what only those scripts and the tests use (the
numerical stress cases, ``bench/stress_cases.py``) stays there, out of the wheel."""
