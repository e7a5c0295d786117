"""The public API: the README's Python example runs, and the package docstring's doctest."""

import doctest
import re
from pathlib import Path

import pytest

import drake_ca

README = Path(__file__).resolve().parent.parent / "README.md"


def readme_python_block() -> str:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert blocks, "README.md has no ```python example"
    return blocks[0]


@pytest.mark.slow
def test_readme_example_runs_and_is_short():
    code = readme_python_block()
    assert len(code.strip().splitlines()) <= 15
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    enc = namespace["enc"]
    assert not enc.collided and enc.min_separation_m > enc.collision_distance_m


@pytest.mark.slow
def test_package_doctest():
    failures, tried = doctest.testmod(drake_ca, verbose=False)
    assert tried > 0 and failures == 0


def test_exports_resolve():
    for name in drake_ca.__all__:
        assert getattr(drake_ca, name) is not None
    assert "simulate" in dir(drake_ca)
