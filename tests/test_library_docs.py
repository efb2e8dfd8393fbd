"""The curated API: docs/library.md shows every name of `vista.__all__` with an example of at
most three lines, the examples run (top to bottom, on the CPU), and `import vista` stays cheap."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from tests.helpers import REPO

SECTION = "## The curated API (`import vista`)"


def _examples() -> list[tuple[list[str], str]]:
    """(names, code) of every example of the curated API section, in page order."""
    text = (REPO / "docs" / "library.md").read_text()
    assert SECTION in text, f"docs/library.md: no section {SECTION!r}"
    section = text.split(SECTION, 1)[1].split("\n## ", 1)[0]
    found = re.findall(r"^### (.+?)\n.*?```python\n(.*?)```", section, flags=re.S | re.M)
    return [(re.findall(r"`vista\.(\w+)`", title), code) for title, code in found]


def test_every_public_name_has_one_example_of_at_most_three_lines():
    import vista

    examples = _examples()
    names = [name for shown, _ in examples for name in shown]
    assert sorted(names) == sorted(vista.__all__) and len(names) == len(set(names))
    for shown, code in examples:
        lines = code.strip().splitlines()
        assert 1 <= len(lines) <= 3, (shown, lines)
        assert all(f"vista.{name}" in code for name in shown), shown  # the example uses its name


def test_the_examples_run(tmp_path, monkeypatch):
    torch = pytest.importorskip("torch")
    previous = torch.get_num_threads()
    torch.set_num_threads(1)  # two cores shared by many processes
    monkeypatch.chdir(tmp_path)  # the examples write under outputs/library
    namespace: dict = {}
    try:
        exec("import torch\nimport vista", namespace)
        for shown, code in _examples():
            try:
                exec(compile(code, f"docs/library.md: vista.{shown[0]}", "exec"), namespace)
            except Exception as error:  # name the example that broke
                raise AssertionError(f"the example of vista.{'/'.join(shown)} failed: {error!r}") from error
    finally:
        torch.set_num_threads(previous)
    result, plan, found = namespace["result"], namespace["plan"], namespace["found"]
    assert result.end_time == pytest.approx(1.0) and result.frames >= 2
    assert plan.poses.shape[1] == 6 and len(found) >= 1
    assert len(namespace["read"]) == len(namespace["frames"]) == 6


def test_import_vista_is_cheap_and_every_name_resolves():
    code = ("import sys, vista\n"
            "heavy = sorted(m for m in ('warp', 'torch', 'numpy', 'hydra', 'omegaconf') if m in sys.modules)\n"
            "print(heavy)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"  # nothing heavy at `import vista`
    import importlib

    import vista

    for name in vista.__all__:
        home = importlib.import_module(vista._EXPORTS[name])
        assert getattr(vista, name) is getattr(home, name), name
        assert name in dir(vista)
    assert vista.sim is importlib.import_module("vista.sim") and "sim" in dir(vista)
    with pytest.raises(AttributeError, match="module 'vista' has no attribute 'make_scen'; the public names are"):
        vista.make_scen  # noqa: B018
