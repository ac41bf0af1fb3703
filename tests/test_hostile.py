"""The hostile-input corpus (wgpu_tex/harness/hostile.py, ``wgpu-tex bench --stress``): one
test per case, each run in a fresh process in a folder of its own. A case fails on a
status it does not allow (70, an internal error, never), a traceback, no one-line message,
a hang past its timeout, a peak RSS over 1 GiB, a temporary left behind, a file written
outside its folder, or its own condition (a user's file deleted, a planted pickle run,
an old image changed, an output written that should have been refused)."""
from __future__ import annotations

import pytest

from wgpu_tex.harness import hostile

CASES = hostile.cases()

# the classes of issue 29, each with at least one case
CLASSES = {"temporaries", "caches", "bounds", "accepted nonsense", "memory", "outputs",
           "one-line errors", "manifest paths", "hangs", "processes", "api"}


def test_every_class_has_cases_and_names_are_unique():
    assert {c.cls for c in CASES} == CLASSES
    names = [c.name for c in CASES]
    assert len(names) == len(set(names))


@pytest.mark.gpu
@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_case_holds(case, tmp_path):
    root = tmp_path / "cases"
    root.mkdir()
    res = hostile.run_case(case, root)
    assert res.ok, f"{case.name}: {'; '.join(res.problems)} (stderr: {res.message!r})"


def test_the_checks_can_fail(tmp_path):
    """A case that expects a refusal of a command that succeeds is reported, with why."""
    case = hostile.Case("renders", "outputs", ("render", "torus", "--size", "16", "-o", "o.png"),
                        expect=(2,), check=hostile._absent("o.png"))
    root = tmp_path / "cases"
    root.mkdir()
    res = hostile.run_case(case, root)
    assert not res.ok
    assert res.problems == ["status 0, expected 2", "wrote o.png"], res.problems
