"""Write files without ever leaving a half-written or overwritten-then-lost result.

Every write of the package goes through :func:`atomic_path` (text, JSON, figures, skops
files, diagrams): the content goes to a hidden temporary file beside the target, which is
renamed onto the target only when complete. A killed process can leave only a hidden
temporary file, named ``.<name>.tmp<pid><suffix>`` (ignored by ``.gitignore``'s ``.*.tmp*``)
and removed by :func:`remove_stale_temps`, which the writers of run folders call on start.

Files that are only meaningful together (a classifier and its sidecar) are replaced through
:func:`atomic_group`: all of them are written to staged names first, then a journal naming
them is written atomically (the commit point), then they are renamed. A reader or writer that
finds a journal finishes the renames (:func:`recover_group`), so a folder is always either
entirely the old set or entirely the new one.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
from pathlib import Path

TEMP_PATTERN = re.compile(r"^\..+\.(tmp|staged)\d+")
"""Names of this module's temporary files (hidden, ``.tmp<pid>`` or ``.staged<pid>``)."""
GROUP_JOURNAL = ".atomic-group.json"
"""The commit record of :func:`atomic_group` (present only while a group is being renamed)."""


def _commit(tmp: Path, path: Path) -> None:
    """The one rename that publishes a written file (tests replace it to simulate a kill)."""
    os.replace(tmp, path)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    The temporary name is hidden and keeps the real suffix (``.x.png.tmp1234.png``): writers
    that pick a format from the extension (matplotlib, skops) still work, and no glob for the
    real files (``gen_*.json``) can pick up a stray temporary file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}{path.suffix}")
    try:
        yield tmp
        _commit(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write text through a temporary file and a rename."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
    return Path(path)


def write_json_atomic(path: str | os.PathLike, document, *, indent: int | None = 1) -> Path:
    """Write JSON (no NaN) through a temporary file and a rename."""
    return write_text_atomic(path, json.dumps(document, indent=indent, allow_nan=False))


def savefig_atomic(fig, path: str | os.PathLike, **kwargs) -> Path:
    """``fig.savefig`` through a temporary file and a rename."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **kwargs)
    return Path(path)


def remove_stale_temps(folder: str | os.PathLike, *, recursive: bool = True) -> list[Path]:
    """Delete the temporary files a killed writer left in ``folder``; return them.

    Call it only when no other process writes into ``folder`` (a run folder on start).
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    recover_group(folder)
    found = folder.rglob(".*") if recursive else folder.glob(".*")
    stale = [p for p in found if p.is_file() and TEMP_PATTERN.match(p.name)]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def recover_group(folder: str | os.PathLike) -> bool:
    """Finish an :func:`atomic_group` whose journal was written; True if there was one.

    Idempotent and safe beside a reader doing the same; without a journal nothing is touched.
    """
    folder = Path(folder)
    journal = folder / GROUP_JOURNAL
    try:
        staged = json.loads(journal.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return False
    for name, tmp_name in staged.items():
        with contextlib.suppress(FileNotFoundError):
            _commit(folder / tmp_name, folder / name)
    journal.unlink(missing_ok=True)
    return True


@contextlib.contextmanager
def atomic_group(folder: str | os.PathLike):
    """Replace several files of ``folder`` together.

    Yields ``stage(name) -> Path``: write each file's new content to the returned path. When
    the block ends without an exception, the set is published as a whole (see the module
    doc); on an exception the staged files are deleted and the old files stay.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    recover_group(folder)
    staged: dict[str, Path] = {}

    def stage(name: str) -> Path:
        if Path(name).name != name or name == GROUP_JOURNAL:
            raise ValueError(f"name={name!r}: a plain file name inside the folder is required")
        tmp = folder / f".{name}.staged{os.getpid()}{Path(name).suffix}"
        staged[name] = tmp
        return tmp

    try:
        yield stage
        missing = sorted(n for n, t in staged.items() if not t.is_file())
        if missing:
            raise ValueError(f"staged files were not written: {missing}")
        write_json_atomic(folder / GROUP_JOURNAL, {n: t.name for n, t in staged.items()})
        recover_group(folder)
    finally:
        if not (folder / GROUP_JOURNAL).exists():
            for t in staged.values():
                t.unlink(missing_ok=True)
