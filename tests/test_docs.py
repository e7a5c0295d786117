"""The docs stay true to the package: the module table, the cited names, the cited paths, and
no import cycle inside a layer.

* every module of ``drake_ca`` is a row of the module table in docs/architecture.md, and every
  row is a module (the list comes from the file system);
* every dotted ``drake_ca.…`` name cited in docs/*.md, README.md or the package's sources
  (docstrings, comments and code) resolves: import the longest module prefix, then ``getattr``
  the rest; a name ending in .py or .md is a file, which must exist;
* every backticked repository path in docs/*.md exists (a pytest node id: its test too);
* inside each layer, no two modules import each other, directly or through others.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import grimp
import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "drake_ca"
DOCS = sorted((ROOT / "docs").glob("*.md"))
LAYERS = ("cli", "evaluation", "learning", "flyability", "sim", "systems", "core")
ARCHITECTURE = ROOT / "docs" / "architecture.md"
MODULE_TABLE_HEADER = "| module | holds |"

NAME = re.compile(r"\bdrake_ca(?:\.[A-Za-z_][A-Za-z0-9_]*)+")
BACKTICKED = re.compile(r"`([^`\n]+)`")
FENCE = re.compile(r"^```.*?^```", re.MULTILINE | re.DOTALL)
PATH_TOKEN = re.compile(r"[\w.\-*{},/]+")

# First path components that are not repository folders: placeholders for output folders and
# files the docs name (``--out DIR``), run-folder-relative files, other projects' files, and
# the sample spelling of a folder named like a flyability spec. Anything else that looks
# like a path must exist in the repository (or, for a layer folder, in the package).
NOT_REPOSITORY_PATHS = {
    "DIR": "an output folder the reader chooses (--out DIR)",
    "out_dir": "a run folder's checkpoints, relative to the run",
    "checkpoints": "a run folder's checkpoints, relative to the run",
    "drake-ca": "a JSON schema name (drake-ca/agent-checkpoint), not a path",
    "neat": "neat-python's own neat/checkpoint.py",
    ".": "the spelling of a relative folder (./flat)",
}
# Repository paths that are written by a command and kept out of git (.gitignore).
OUTPUT_PATHS = {"training/campaign/run/", "drake-ca-demo/"}


# ---- the module table --------------------------------------------------------------------

def package_modules() -> set[str]:
    """Every module of the package as ``layer/name`` (``evaluation/campaign/config``)."""
    modules = set()
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).with_suffix("")
        if rel.name in ("__init__", "__main__") or len(rel.parts) < 2:
            continue
        modules.add(rel.as_posix())
    return modules


def table_modules(text: str) -> list[str]:
    """The module column of the module table (``| module | holds |``) in ``text``."""
    lines = text.splitlines()
    try:
        start = lines.index(MODULE_TABLE_HEADER)
    except ValueError:
        pytest.fail(f"docs/architecture.md has no table headed {MODULE_TABLE_HEADER!r}")
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cell = line.split("|")[1].strip()
        match = re.fullmatch(r"`([a-z][a-z0-9_/]*)`", cell)
        assert match, f"module cell {cell!r} is not one backticked layer/module name"
        rows.append(match.group(1))
    return rows


def table_problems(text: str) -> list[str]:
    rows = table_modules(text)
    modules = package_modules()
    problems = [f"{m}: missing from the module table" for m in sorted(modules - set(rows))]
    problems += [f"{m}: in the table but not a module" for m in sorted(set(rows) - modules)]
    problems += [f"{m}: listed twice" for m in sorted({m for m in rows if rows.count(m) > 1})]
    layer_order = [LAYERS.index(m.split("/")[0]) for m in rows if m.split("/")[0] in LAYERS]
    if layer_order != sorted(layer_order):
        problems.append("rows are not grouped by layer, top to bottom")
    return problems


def test_module_table_lists_every_module():
    problems = table_problems(ARCHITECTURE.read_text())
    assert not problems, "\n".join(problems)


def test_module_table_check_catches_a_missing_row():
    text = ARCHITECTURE.read_text()
    row = next(line for line in text.splitlines() if line.startswith("| `sim/flight` |"))
    assert table_problems(text.replace(row + "\n", "")) == ["sim/flight: missing from the module table"]


# ---- dotted names --------------------------------------------------------------------------

def cited_names() -> list[tuple[str, str]]:
    """``(where, name)`` of every dotted drake_ca name in the docs, README and package sources.

    A source file is read whole, so its docstrings and comments are read with its code (whose
    imports name modules that exist, or the package would not import): the scan stays a plain
    regex, without tokenizing.
    """
    cited = []
    for path in [*DOCS, ROOT / "README.md", *sorted(PACKAGE.rglob("*.py"))]:
        for number, line in enumerate(path.read_text().splitlines(), 1):
            cited += [(f"{path.relative_to(ROOT)}:{number}", n) for n in NAME.findall(line)]
    return cited


def resolve(name: str) -> str | None:
    """None when ``name`` resolves, else why not."""
    if name.endswith((".py", ".md")):
        stem, suffix = name.rsplit(".", 1)
        path = ROOT.joinpath(*stem.split(".")).with_suffix("." + suffix)
        return None if path.exists() else f"no file {path.relative_to(ROOT)}"
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError as error:
            if error.name is None or not ".".join(parts).startswith(error.name):
                raise  # a missing third-party module is an environment problem, not a doc one
            continue
        for attr in parts[cut:]:
            if not hasattr(obj, attr):
                return f"{'.'.join(parts[:cut])} has no {'.'.join(parts[cut:])}"
            obj = getattr(obj, attr)
        return None
    return "no such module"  # pragma: no cover - parts[0] is drake_ca, which imports


@pytest.mark.slow  # ~5 s of imports (Drake, scipy.stats, ...) when run alone
def test_every_cited_name_resolves():
    cited = cited_names()
    assert len(cited) > 100  # the scan sees the docstrings, not nothing
    problems = []
    for name in sorted({n for _, n in cited}):
        why = resolve(name)
        if why:
            places = ", ".join(w for w, n in cited if n == name)
            problems.append(f"{name} ({places}): {why}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize(
    "name",
    ["drake_ca.classifier_store", "drake_ca.core.rotations.no_such_name", "drake_ca.core.flatness",
     "drake_ca.core.flatness.py"],
)
def test_resolve_catches_a_stale_name(name):
    assert resolve(name) is not None


# ---- repository paths in the docs ----------------------------------------------------------

def doc_paths() -> list[tuple[str, str]]:
    """``(where, path)`` of every backticked path-like token of docs/*.md, outside code blocks."""
    found = []
    for doc in DOCS:
        text = FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), doc.read_text())
        for number, line in enumerate(text.splitlines(), 1):
            for span in BACKTICKED.findall(line):
                token = span.strip()
                if "/" in token and "://" not in token and PATH_TOKEN.fullmatch(token.split("::")[0]):
                    found.append((f"{doc.relative_to(ROOT)}:{number}", token))
    return found


def expand(pattern: str) -> list[str]:
    """``a/{b,c}.csv`` -> ``a/b.csv``, ``a/c.csv``."""
    match = re.search(r"\{([^{}]*)\}", pattern)
    if not match:
        return [pattern]
    return [p for option in match.group(1).split(",")
            for p in expand(pattern[:match.start()] + option + pattern[match.end():])]


def path_problem(token: str) -> str | None:
    """None when the backticked ``token`` is fine, else why not.

    A pytest node id (``tests/x.py::test_y``) must name a test defined in its file.
    """
    token, *node = token.split("::")
    if node and (ROOT / token).is_file():
        test = re.sub(r"\[.*\]$", "", node[-1])
        if not re.search(rf"^\s*def {re.escape(test)}\(", (ROOT / token).read_text(), re.MULTILINE):
            return f"{token} defines no {test}"
    if token in OUTPUT_PATHS:
        return None
    first = token.split("/")[0]
    if not first or first in NOT_REPOSITORY_PATHS:  # an absolute path is not a repository's
        return None
    if first in LAYERS:
        base = PACKAGE  # a path inside the package, written from its layer folder
    elif (ROOT / first).exists():
        base = ROOT
    else:
        return f"{first}/ is neither a repository folder nor listed in NOT_REPOSITORY_PATHS"
    for candidate in expand(token):
        spellings = [candidate.rstrip("/")]
        if base is PACKAGE and "." not in candidate:
            spellings.append(candidate + ".py")  # a module named as in the module table
        if not any(any(base.glob(s)) for s in spellings):
            return f"{candidate} does not exist"
    return None


def test_every_doc_path_exists():
    problems = [f"{where}: `{token}`: {why}" for where, token in doc_paths()
                if (why := path_problem(token))]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize(
    "token", ["drake_ca/core/flatness.py", "core/flatness.py", "tests/test_flight.py",
              "training/no_such_dir/", "trainig/models", "tests/test_docs.py::test_no_such_test"],
)
def test_path_check_catches_a_stale_path(token):
    assert path_problem(token) is not None


# ---- no import cycle inside a layer --------------------------------------------------------

# Cycles known and not yet removed, each with what removes it. The test fails on any other
# cycle, and on a listed one that is gone (so the list cannot outlive its cycles).
KNOWN_CYCLES: dict = {}
"""Cycles inside a layer that are allowed, with the reason (none)."""

def layer_cycles(graph) -> list[list[str]]:
    """The import cycles inside each layer: strongly connected sets of more than one module."""
    cycles = []
    for layer in LAYERS:
        package = f"drake_ca.{layer}"
        members = {package, *graph.find_descendants(package)}
        edges = {m: sorted(graph.find_modules_directly_imported_by(m) & members) for m in members}
        cycles += [c for c in strongly_connected(edges) if len(c) > 1]
    return cycles


def strongly_connected(edges: dict[str, list[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components, iteratively (no recursion limit)."""
    index, low, on_stack, stack, components = {}, {}, set(), [], []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(edges[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    components.append(sorted(component))
            elif child not in index:
                index[child] = low[child] = len(index)
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(edges[child])))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return components


@pytest.fixture(scope="module")
def import_graph():
    return grimp.build_graph("drake_ca", cache_dir=None)


def test_no_import_cycle_inside_a_layer(import_graph):
    cycles = {tuple(c) for c in layer_cycles(import_graph)}
    assert not cycles - set(KNOWN_CYCLES), "import cycles inside a layer"
    assert not set(KNOWN_CYCLES) - cycles, "a KNOWN_CYCLES entry is gone: remove it"


def test_cycle_check_catches_a_cycle(import_graph):
    # The cycle issue 15 removed: the encounter diagram (now world) <-> orca_reference, here
    # through a third module too, so the check sees indirect cycles.
    graph = import_graph  # the module fixture is not reused after this test
    assert graph.direct_import_exists(importer="drake_ca.systems.world",
                                      imported="drake_ca.systems.orca_reference")
    graph.add_import(importer="drake_ca.systems.orca_reference", imported="drake_ca.systems.uav")
    graph.add_import(importer="drake_ca.systems.uav", imported="drake_ca.systems.world")
    new = [c for c in layer_cycles(graph) if tuple(c) not in KNOWN_CYCLES]
    assert new == [["drake_ca.systems.orca_reference", "drake_ca.systems.uav",
                    "drake_ca.systems.world"]]


def _orphan_strings(tree) -> list[int]:
    """Line numbers of string statements that document nothing: not a module, class or function
    docstring (the first statement of its body) and not an attribute docstring (right after an
    assignment)."""
    import ast

    out = []
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if not isinstance(body, list):
            continue
        for i, stmt in enumerate(body):
            if (i and isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant)
                    and isinstance(stmt.value.value, str)
                    and not isinstance(body[i - 1], (ast.Assign, ast.AnnAssign))):
                out.append(stmt.lineno)
    return out


def test_no_string_statement_documents_nothing():
    import ast

    bad = [f"{path.relative_to(ROOT)}:{line}" for path in sorted(PACKAGE.rglob("*.py"))
           for line in _orphan_strings(ast.parse(path.read_text()))]
    assert not bad, bad


def test_orphan_string_check_catches_one():
    import ast

    code = 'import os\n"""about nothing"""\nX = 1\n"""X"""\n\n\nclass A:\n    """A."""\n\n    def f(self):\n        pass\n    """after f"""\n'
    assert _orphan_strings(ast.parse(code)) == [2, 12]
