"""Every shell command README.md shows runs as written (exit 0; ``--json``: one JSON object).

README.md is read when the tests are collected, so the tests follow its edits. A command is
a line of a fenced ``bash`` block (split at ``&&``) or an inline code span that starts with a
program (``drake-ca``, ``python``, ``pip``, ...), in a table or in prose. Each one is in
exactly one of three lists below: :data:`RUN` (run as written), :data:`TEMPLATES` (usage
syntax such as ``[--opt]``, ``a|b``, ``...`` or a placeholder like ``DIR``, ``F``, ``ADDR``,
``DEG``: not runnable) and :data:`NOT_RUN` (runnable, but not here, with the reason).
``test_every_readme_command_is_classified`` fails on a README command in none of them, and on
a listed command the README no longer shows, so a new command cannot be skipped silently.

Where the commands run: the README's relative paths (``diagrams/``,
``training/models``, ``--out training/report``) are relative to the repository root, so each
command runs in a temporary folder that mirrors the root by symbolic links. The folders a
command writes (its ``--out``) are real folders of the temporary tree, so a command that
would regenerate a committed report (``--out training/report``) writes a fresh one beside
the links instead; inputs are read through the links. Nothing in the repository is written.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"

PROGRAMS = ("drake-ca", "python", "python3", "pip", "pytest", "lint-imports", "ruff", "cmp",
            ".ci/run", "git", "bash", "sh", "make")
"""First words that make an inline code span a shell command."""

RUN = {
    "drake-ca demo": 900,
    "drake-ca diagram --out diagrams/": 600,
    "lint-imports": 600,
    "drake-ca vehicles --json": 300,
    "drake-ca traffic --scenario circle --uavs 16 --levels --png circle.png --json": 600,
}
"""Commands run as written, with their timeout (s). All but :data:`FAST` take more than 3 s
(each imports pydrake), so they are marked slow; a new command is slow until listed in FAST."""

FAST = {"lint-imports"}
"""RUN commands of at most 3 s (the import-linter contract: about 1.5 s)."""

TEMPLATES = {
    "drake-ca required-range [--policy F] [--protocol split|hedge] [--write]",
    "drake-ca range --angle 180 --strategy dc --magnitude 30 [--json]",
    "drake-ca simulate --angle 90 --range 60 --strategy dc --magnitude 30 "
    "[--controller flatness|pd] [--html F] [--log F.csv] [--json]",
    "drake-ca classifier generate [--sampling uniform|boundary]",
    "drake-ca train [--config F] [--population N] [--generations G] [--seed S] [--workers K | "
    "--dask-local K | --dask-scheduler ADDR] [--out DIR] [--resume] [--baseline neat-python]",
    "drake-ca evaluate [--policy F] [--angles 1:180] [--fidelity geometric|drake|both] [--out DIR]",
    "drake-ca offline --angle DEG [--method nlopt|pso|grid]",
    "drake-ca orca [--angles ...]",
    "drake-ca traffic --scenario circle|streams|random --uavs N [--driver model|orca] [--levels|--hedge] "
    "[--latency S --position-noise M --estimator predict] [--html F] [--json]",
    "drake-ca limit --angle DEG [--angles SPEC] [--max-tilt-deg DEG] [--json]",
    "drake-ca campaign --config F [--samples N] [--workers K | --dask-local K | "
    "--dask-scheduler ADDR] --out DIR [--resume]",
    "drake-ca demo [--out DIR]",
}
"""Usage templates (not runnable as written)."""

TEMPLATE_SYNTAX = re.compile(r"\[|\||\.\.\.|\b(DIR|F|ADDR|DEG|SPEC|N|G|S|K|M|FILE)\b")

NOT_RUN = {
    "pip install -e .": "installs the package; CI installs it this way before the suite runs",
    "pip install -e '.[test]'": "installs the test extras; .ci/run does this before the suite",
    "pytest": "the whole suite, which contains this test",
    'pytest -m "not slow"': "the fast lane of the suite, which contains this test",
    "drake-ca limit --angle 180 --json": "run as written, in process, by "
        "tests/evaluation/test_limit.py::head_on (main(['limit', '--angle', '180', '--json'])), "
        "whose assertions check its output; a second 6-14 min solve here would add nothing",
    ".ci/run": "the CI entry point: the install and the whole suite, which contains this test",
}
"""Runnable commands this test does not run, with the reason."""

def _normalise(text: str) -> str:
    return " ".join(text.replace("\\|", "|").split())


def readme_commands(text: str) -> list[str]:
    """The shell commands of a README text, in order, each once."""
    commands = []
    fenced = re.compile(r"^```([A-Za-z]*)\n(.*?)^```", re.S | re.M)
    for lang, body in fenced.findall(text):
        if lang in ("bash", "sh", "shell", "console"):
            for line in body.splitlines():
                line = line.strip().removeprefix("$ ")
                if line and not line.startswith("#"):
                    commands += [part.strip() for part in line.split("&&")]
    prose = fenced.sub("", text)
    for span in re.findall(r"`([^`]+)`", prose):
        span = _normalise(span)
        if span.split(" ", 1)[0] in PROGRAMS:
            commands += [part.strip() for part in span.split("&&")]
    return list(dict.fromkeys(_normalise(c) for c in commands))


COMMANDS = readme_commands(README.read_text())


def test_readme_command_extraction():
    """Fenced lines split at ``&&``, inline spans across line breaks and table escapes."""
    text = ("```bash\npip install -e . && drake-ca demo\n# comment\n```\n"
            "| `drake-ca a [--x y\\|z]` | run `drake-ca b\n--out d` then `fit` or `--json` |\n"
            "```python\nimport os\n```\n")
    assert readme_commands(text) == ["pip install -e .", "drake-ca demo", "drake-ca a [--x y|z]",
                                     "drake-ca b --out d"]


def classification_problems(commands: list[str]) -> list[str]:
    """What is wrong with the lists for these commands (empty: each is in exactly one list)."""
    lists = {"RUN": set(RUN), "TEMPLATES": TEMPLATES, "NOT_RUN": set(NOT_RUN)}
    problems = [f"in none of RUN, TEMPLATES, NOT_RUN: {c!r}" for c in commands
                if not any(c in listed for listed in lists.values())]
    problems += [f"in more than one list: {c!r}" for c in commands
                 if sum(c in listed for listed in lists.values()) > 1]
    lists["FAST"] = FAST
    problems += [f"{name} lists {c!r}, which the README no longer shows"
                 for name, listed in lists.items() for c in sorted(set(listed) - set(commands))]
    problems += [f"FAST lists {c!r}, which is not in RUN" for c in sorted(FAST - set(RUN))]
    problems += [f"listed as a template but has no template syntax (run it): {t!r}"
                 for t in sorted(TEMPLATES) if not TEMPLATE_SYNTAX.search(t)]
    problems += [f"in RUN but has template syntax: {c!r}" for c in RUN if TEMPLATE_SYNTAX.search(c)]
    return problems


def test_every_readme_command_is_classified():
    assert COMMANDS, "README.md shows no shell command"
    assert classification_problems(COMMANDS) == []


def test_an_unlisted_or_stale_command_is_reported():
    assert classification_problems([*COMMANDS, "drake-ca new --thing"]) == [
        "in none of RUN, TEMPLATES, NOT_RUN: 'drake-ca new --thing'"]
    dropped = next(c for c in COMMANDS if c in RUN)
    assert classification_problems([c for c in COMMANDS if c != dropped]) == [
        f"RUN lists {dropped!r}, which the README no longer shows"]


def _outputs(command: str) -> list[Path]:
    """Relative paths the command writes (its ``--out``, ``--html`` and ``--log`` values)."""
    words = shlex.split(command)
    return [Path(words[i + 1]) for i, w in enumerate(words[:-1])
            if w in ("--out", "--html", "--log") and not Path(words[i + 1]).is_absolute()]


def _tracked() -> set[Path]:
    """Every tracked file of the repository and every folder above one (working folders and
    caches are not linked, so a command cannot write into them through a link)."""
    files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True,
                           text=True, check=True).stdout.split("\0")
    paths = {Path(f) for f in files if f}
    return paths | {parent for f in paths for parent in f.parents}


def _mirror(src: Path, dst: Path, outputs: list[Path], tracked: set[Path] | None = None) -> None:
    """Link the tracked entries of ``src`` into ``dst``; those above an output are real folders."""
    tracked = _tracked() if tracked is None else tracked
    dst.mkdir(parents=True, exist_ok=True)
    for child in src.iterdir():
        rel = child.relative_to(ROOT)
        if rel not in tracked:
            continue
        if any(rel == out for out in outputs):
            continue  # the command writes it: a fresh folder of the temporary tree
        if child.is_dir() and any(rel in out.parents for out in outputs):
            _mirror(child, dst / child.name, outputs, tracked)
        else:
            (dst / child.name).symlink_to(child)


def _run_readme_command(command: str, tmp_path: Path, timeout_s: float):
    """Run ``command`` with bash in a mirror of the root: ``(completed process, root, outputs)``."""
    outputs = [Path(os.path.normpath(p)) for p in _outputs(command)]
    work = tmp_path / "root"
    _mirror(ROOT, work, outputs)
    # `python` and the entry points are this interpreter's, as after the README's install.
    path = os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])
    proc = subprocess.run(["bash", "-c", command], cwd=work, env=dict(os.environ, PATH=path),
                          capture_output=True, text=True, timeout=timeout_s)
    return proc, work, outputs


def _run_params():
    params = []
    for c in COMMANDS:
        if c in TEMPLATES or c in NOT_RUN:
            continue
        marks = () if c in FAST else pytest.mark.slow
        params.append(pytest.param(c, marks=marks, id=c[:60]))
    return params


@pytest.mark.parametrize("command", _run_params())
def test_readme_command_runs_as_written(command, tmp_path):
    """Exit 0; with ``--json`` exactly one JSON object on stdout; each ``--out`` written."""
    proc, work, outputs = _run_readme_command(command, tmp_path, RUN.get(command, 1800))
    assert proc.returncode == 0, f"{command!r} exited {proc.returncode}:\n{proc.stderr[-3000:]}"
    if "--json" in shlex.split(command):
        payload = json.loads(proc.stdout)
        assert isinstance(payload, dict), f"{command!r} printed a {type(payload).__name__}"
    for out in outputs:
        written = work / out
        assert written.exists() and not written.is_symlink(), f"{command!r} did not write {out}"


def test_mirror_keeps_outputs_out_of_the_repository(tmp_path):
    """The temporary tree links inputs and leaves the outputs as fresh, real paths."""
    outputs = [Path("training/report")]
    _mirror(ROOT, tmp_path, outputs)
    assert (tmp_path / "training").is_dir() and not (tmp_path / "training").is_symlink()
    assert not (tmp_path / "training" / "report").exists()
    assert (tmp_path / "training" / "models").resolve() == ROOT / "training" / "models"
    assert (tmp_path / "README.md").is_symlink() and not (tmp_path / ".git").exists()
    assert not (tmp_path / ".import_linter_cache").exists()  # untracked: not linked


def test_the_limit_command_is_run_by_its_own_test():
    """The README's limit command is not run twice: tests/evaluation/test_limit.py runs the same
    argv in process (see NOT_RUN); this holds it to that."""
    command = "drake-ca limit --angle 180 --json"
    assert command in COMMANDS and command in NOT_RUN
    source = (ROOT / "tests" / "evaluation" / "test_limit.py").read_text()
    argv = shlex.split(command)[1:]
    assert "main([" + ", ".join(f'"{a}"' for a in argv) + "])" in source
