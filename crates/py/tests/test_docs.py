"""Every `python` example of docs/python.md runs, from the repository's root."""
import os
import pathlib
import re

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]
DOC = REPO / "docs" / "python.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)


def test_the_page_has_examples():
    assert len(BLOCKS) >= 4


@pytest.mark.parametrize("k", range(len(BLOCKS)))
def test_example_runs(k, monkeypatch):
    monkeypatch.chdir(REPO)
    exec(compile(BLOCKS[k], f"{DOC}:example {k + 1}", "exec"), {})
