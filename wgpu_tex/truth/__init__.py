"""The CPU ground truth: a float64 ray caster with the GPU path's conventions
(``reference``), and the error metrics against it (``metrics``)."""
