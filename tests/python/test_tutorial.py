"""docs/python.md is run as it is written: its Python blocks in order, in one namespace, from a
folder whose data/ is the repository's (so the files it writes land in a temporary folder)."""

import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def blocks():
    text = open(os.path.join(ROOT, "docs", "python.md"), encoding="utf-8").read()
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_the_tutorial_runs(tmp_path, monkeypatch, capsys):
    code = blocks()
    assert len(code) >= 8, "the tutorial's code blocks were not found"
    os.symlink(os.path.join(ROOT, "data"), tmp_path / "data")
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "tutorial"}
    for k, block in enumerate(code, start=1):
        exec(compile(block, f"docs/python.md block {k}", "exec"), namespace)
    assert (tmp_path / "roll-bode.png").stat().st_size > 10_000
    assert (tmp_path / "quad.yaml").read_text().count("roll_rate") == 1
    out = capsys.readouterr().out
    assert "17022 samples, 35 channels" in out and "simulated from rest" in out
