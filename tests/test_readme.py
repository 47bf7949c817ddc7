"""The README's code that says it runs as written on the built-in data does run."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_transition_block_runs_as_written(tmp_path, monkeypatch, capsys):
    text = README.read_text(encoding="utf-8")
    i = text.index("this block runs as written on the")
    block = re.search(r"```python\n(.*?)```", text[i:], re.S)
    assert block, "no python block after the sentence"
    monkeypatch.chdir(tmp_path)  # c.save("walk.bvh") writes walk.clip.json here
    exec(compile(block.group(1), "README.md", "exec"), {})
    assert (tmp_path / "walk.clip.json").is_file()
    out = capsys.readouterr().out
    assert "previous" in out or "transition" in out
