"""Benchmark and stress harnesses (not the library): frame time against a minimal wgpu-py
program and peers, time against error, numerical stress cases. The ``bench`` command and
the scripts in the top-level ``bench/`` folder import them."""
