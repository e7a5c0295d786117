"""CLI fuzz test (issue 10, item 5): hypothesis-generated argument vectors for every subcommand.

Every argv must end with exit status 0 or 2 -- never a traceback, never an internal error
(status 1) -- and with status 2 stderr is exactly one line. The functions that do the real
work of the long-running subcommands (Drake runs, training, evaluation, sample generation,
fitting) are replaced by a stub that stops the command as soon as all of its validation has
passed: every input that would compute for long must be cut off by validation, which is
checked up front. The cheap subcommands (``range``, ``classifier predict``) run for real.

Examples per subcommand: ``DRAKE_CA_FUZZ_EXAMPLES`` (default 30, about 400 in all, a few
seconds). The issue's count was run once locally with ``DRAKE_CA_FUZZ_EXAMPLES=200``
(15 subcommands, 3000 argument vectors).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drake_ca.cli.main import main
from drake_ca.evaluation.generalisation import DEFAULT_POLICY
from drake_ca.flyability.store import DEFAULT_MODELS_DIR

EXAMPLES = int(os.environ.get("DRAKE_CA_FUZZ_EXAMPLES", "30"))
ROOT = Path(__file__).resolve().parents[2]
POLICY = Path(DEFAULT_POLICY)  # the committed network, wherever the package keeps it


class Reached(BaseException):  # not an Exception: main() must not catch it
    """Raised by a stub: validation passed and the real work would start here."""


def _stub(*args, **kwargs):
    raise Reached


STUBS = [
    "drake_ca.cli.simulate.simulate", "drake_ca.cli.simulate.write_diagrams",
    "drake_ca.cli.train.train", "drake_ca.cli.train.train_neat",
    "drake_ca.cli.evaluate.evaluate", "drake_ca.cli.demo.run_demo",
    "drake_ca.cli.classifier.generate", "drake_ca.cli.classifier.fit", "drake_ca.cli.classifier.plot_boundary",
    "drake_ca.cli.orca.simulate_orca", "drake_ca.cli.orca.required_ranges",
    "drake_ca.cli.offline.offline_optimum", "drake_ca.cli.traffic.fly_traffic",
]


@pytest.fixture(scope="module")
def paths(tmp_path_factory):
    """Files and folders the path options draw from, good and bad."""
    d = tmp_path_factory.mktemp("fuzz")
    (d / "afile").write_text("x")
    (d / "adir").mkdir()
    (d / "deep.json").write_text("[" * 50_000 + "]" * 50_000)
    (d / "bad.json").write_text("{not json")
    (d / "binary.json").write_bytes(b"\xff\xfe\x00\x01")
    doc = json.loads(POLICY.read_text())
    doc["input_scaling"]["position_bound_m"] = True
    (d / "scaling_true.json").write_text(json.dumps(doc))
    doc = json.loads(POLICY.read_text())
    doc["edges"][0]["weight"] = "0.5"
    (d / "weight_str.json").write_text(json.dumps(doc))
    doc = json.loads(POLICY.read_text())
    doc["nodes"] += [{"id": 8 + i, "type": "hidden", "activation": "sigmoid"} for i in range(5000)]
    (d / "huge.json").write_text(json.dumps(doc))
    (d / "bad.toml").write_text('population = "100"\n')
    (d / "broken.toml").write_text("population = [\n")
    (d / "table.toml").write_text("[a]\n[a.b]\nx = 1\n")
    return {
        "file": str(d / "afile"), "dir": str(d / "adir"), "under_file": str(d / "afile" / "x"),
        "missing": str(d / "missing" / "y"), "new_dir": str(d / "out"), "new_file": str(d / "out.json"),
        "deep": str(d / "deep.json"), "bad_json": str(d / "bad.json"), "binary": str(d / "binary.json"),
        "scaling_true": str(d / "scaling_true.json"), "weight_str": str(d / "weight_str.json"),
        "huge": str(d / "huge.json"), "policy": str(POLICY), "bad_toml": str(d / "bad.toml"),
        "broken_toml": str(d / "broken.toml"), "table_toml": str(d / "table.toml"),
        "agent_toml": str(ROOT / "training" / "agent.toml"), "models": str(DEFAULT_MODELS_DIR),
        "empty": "", "nul": "a\x00b", "long": "x" * 300,
    }


NUMBERS = st.one_of(
    st.sampled_from(["0", "-1", "1", "2", "5", "10", "30", "90", "180", "181", "1e9", "-1e9", "1e300", "nan",
                     "inf", "-inf", "0.5", "1e-12", "16.67", "0.1", "3", "-5", "abc", "", "1,2", "0x10",
                     "99999999999999999999999"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-10**6, max_value=10**9).map(str),
)
INTS = st.one_of(st.sampled_from(["0", "-1", "1", "2", "3", "256", "257", "1000000", "10000000000", "1.5", "x",
                                  "-5", "99999999999999999999"]),
                 st.integers(min_value=-10, max_value=10**7).map(str))


def num(lo: float, hi: float):
    """Two thirds in the valid range [lo, hi] (its ends included), a third anything."""
    return st.one_of(st.floats(min_value=lo, max_value=hi).map(repr),
                     st.sampled_from([repr(float(lo)), repr(float(hi)), repr((lo + hi) / 2)]), NUMBERS)


def integer(lo: int, hi: int):
    return st.one_of(st.integers(min_value=lo, max_value=hi).map(str), INTS)


ANGLE_SPECS = st.one_of(
    st.sampled_from(["1:180", "5:180:5", "90", "10,20,30", "1:180:1e-4", "0:200", "a:b", "180:1", "1:2:0",
                     "1:2:-1", "1,inf", "1,nan", "1:180:0.01", ",", ":", "1:2:3:4", "45", "30:60:15", ""]),
    NUMBERS,
    st.lists(st.floats(min_value=-10, max_value=200, allow_nan=False), min_size=1, max_size=5)
    .map(lambda xs: ",".join(f"{x:g}" for x in xs)),
)
TEXT = st.text(max_size=12)

# Options per subcommand: name -> a strategy of values ("PATH:kind" values are resolved
# from the ``paths`` fixture); None marks a flag.
OUT_DIRS = st.sampled_from(["PATH:new_dir", "PATH:file", "PATH:under_file", "PATH:dir", "PATH:empty",
                            "PATH:nul", "PATH:long"])
OUT_FILES = st.sampled_from(["PATH:new_file", "PATH:file", "PATH:under_file", "PATH:dir", "PATH:empty",
                             "PATH:nul", "PATH:long"])
POLICIES = st.sampled_from(["PATH:policy", "PATH:deep", "PATH:bad_json", "PATH:binary", "PATH:scaling_true",
                            "PATH:weight_str", "PATH:huge", "PATH:dir", "PATH:missing", "PATH:file"])
FLYABILITY = st.sampled_from(["default", "none", "model", "PATH:models", "PATH:dir", "PATH:missing",
                              "PATH:file", "/nonexistent"])
SCHEDULERS = st.sampled_from(["foo", "", "tcp://", "http://x", "a b"])  # never a reachable address

COMMANDS = {
    "range": {"--angle": num(0.5, 180), "--angles": ANGLE_SPECS, "--strategy": st.sampled_from(["sc", "dc", "sc", "dc", "x"]),
              "--magnitude": num(0, 5), "--tol": num(1e-4, 0.1), "--timing": st.sampled_from(["default", "paper", "x"]),
              "--flyability": st.sampled_from(["none", "model", "x"]), "--json": None},
    "simulate": {"--angle": num(0.5, 180), "--range": num(1.5, 200), "--policy": POLICIES,
                 "--strategy": st.sampled_from(["sc", "dc", "x"]), "--magnitude": num(0, 5), "--t-end": num(0.01, 60),
                 "--html": OUT_FILES, "--log": OUT_FILES, "--controller": st.sampled_from(["pd", "flatness", "x"]),
                 "--json": None},
    "diagram": {"--out": OUT_DIRS, "--depth": integer(0, 100)},
    "offline": {"--angle": num(0.5, 180), "--method": st.sampled_from(["grid", "pso", "nlopt", "x"]), "--points": INTS,
                "--max-evals": integer(1, 10_000), "--seed": INTS, "--tol": num(1e-6, 0.142), "--flyability": FLYABILITY, "--json": None},
    "orca": {"--angles": ANGLE_SPECS, "--range": num(0.1, 200), "--tol": num(1e-3, 0.142),
             "--time-horizon": num(0.1, 60), "--radius-scale": num(0.1, 10), "--workers": integer(1, 256), "--out": OUT_FILES, "--json": None},
    "traffic": {"--scenario": st.sampled_from(["circle", "streams", "random", "x", ""]), "--uavs": integer(2, 64),
                "--driver": st.sampled_from(["model", "orca", "x"]), "--policy": POLICIES, "--range": num(0.1, 200),
                "--seed": INTS, "--radius": num(1, 1000), "--spacing": num(1.42, 1000), "--angle": num(0.5, 180),
                "--density": num(1, 1000), "--flight-time": num(1, 100), "--levels": None, "--html": OUT_FILES,
                "--no-progress": None, "--json": None},
    "demo": {"--out": OUT_DIRS, "--seed": INTS, "--policy": POLICIES, "--json": None},
    "train": {"--config": st.sampled_from(["PATH:agent_toml", "PATH:bad_toml", "PATH:broken_toml", "PATH:table_toml",
                                           "PATH:dir", "PATH:missing", "PATH:policy"]),
              "--population": integer(2, 10_000), "--generations": integer(1, 10_000), "--seed": INTS,
              "--workers": integer(1, 256), "--dask-local": INTS,
              "--dask-scheduler": SCHEDULERS, "--out": OUT_DIRS, "--resume": None, "--flyability": FLYABILITY,
              "--baseline": st.sampled_from(["agent", "neat-python", "x"]), "--no-progress": None, "--json": None},
    "evaluate": {"--policy": POLICIES, "--angles": ANGLE_SPECS, "--fidelity": st.sampled_from(
                 ["geometric", "drake", "both", "x"]), "--out": OUT_DIRS, "--workers": INTS, "--grid-points": INTS,
                 "--drake-angles": ANGLE_SPECS, "--orca": None, "--orca-angles": ANGLE_SPECS,
                 "--history": st.sampled_from(["PATH:file", "PATH:dir", "PATH:missing"]),
                 "--flyability": FLYABILITY, "--no-progress": None, "--json": None},
    "classifier generate": {"--strategy": st.sampled_from(["dc", "sc", "both", "x"]), "--samples": INTS,
                            "--workers": INTS, "--dask-scheduler": SCHEDULERS, "--seed": INTS,
                            "--out": st.one_of(OUT_DIRS, OUT_FILES, st.just("PATH:dir")), "--no-progress": None,
                            "--sampling": st.sampled_from(["uniform", "boundary", "x"])},
    "classifier fit": {"--data": st.sampled_from(["PATH:dir", "PATH:file", "PATH:missing"]), "--out": OUT_DIRS,
                       "--seed": INTS, "--json": None},
    "classifier predict": {"--strategy": st.sampled_from(["dc", "sc", "sc", "dc", "x", "both"]), "--speed": num(5, 25),
                           "--magnitude": num(0, 5), "--tau": num(0.05, 9.9), "--role": st.sampled_from(
                               ["1", "-1", "0", "7", "2"]),
                           "--models": st.sampled_from(["PATH:models", "PATH:dir", "PATH:missing", "PATH:file"]),
                           "--extrapolate": None, "--json": None},
    "classifier plot": {"--data": st.sampled_from(["PATH:dir", "PATH:file", "PATH:missing"]),
                        "--models": st.sampled_from(["PATH:models", "PATH:dir", "PATH:missing"]), "--out": OUT_FILES,
                        "--speed": NUMBERS},
}
REQUIRED = {  # options given in most examples, so that validation gets past argparse
    "range": ["--angle", "--strategy", "--magnitude"], "simulate": ["--angle", "--range"], "offline": ["--angle"],
    "traffic": ["--scenario", "--uavs"],
    "classifier predict": ["--strategy", "--speed", "--magnitude", "--tau"],
}


@st.composite
def argvs(draw, command: str):
    options = COMMANDS[command]
    names = sorted(options)
    required = REQUIRED.get(command, [])
    chosen = draw(st.lists(st.sampled_from(names), max_size=4, unique=True))
    if draw(st.integers(0, 4)) > 0:
        chosen = list(dict.fromkeys([*required, *chosen]))
    argv = command.split()
    for name in chosen:
        strat = options[name]
        argv.append(name)
        if strat is not None and draw(st.integers(0, 20)) > 0:  # sometimes the value is missing
            argv.append(draw(strat))
    if draw(st.integers(0, 10)) == 0:
        argv.insert(draw(st.integers(0, len(argv))), draw(st.one_of(TEXT, st.just("--help"), st.just("--"))))
    return argv


def run_argv(argv, paths):
    argv = [paths[a[5:]] if isinstance(a, str) and a.startswith("PATH:") else a for a in argv]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
            code = exc.code if isinstance(exc.code, int) else 2
        except Reached:
            code = 0
    return argv, code, err.getvalue()


COUNT = {"n": 0}


@pytest.fixture(scope="module", autouse=True)
def stubs():
    patcher = pytest.MonkeyPatch()
    for target in STUBS:
        patcher.setattr(target, _stub)
    patcher.delenv("DRAKE_CA_TRACEBACK", raising=False)
    yield
    patcher.undo()
    print(f"\nCLI fuzz: {COUNT['n']} argument vectors")


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.slow
def test_cli_fuzz(command, paths):
    @settings(max_examples=EXAMPLES, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                     HealthCheck.function_scoped_fixture])
    @given(argv=argvs(command))
    def check(argv):
        argv, code, err = run_argv(argv, paths)
        COUNT["n"] += 1
        assert "Traceback" not in err, (argv, err)
        assert code in (0, 2), (argv, code, err)
        if code == 2:
            assert err.count("\n") == 1 and err.endswith("\n"), (argv, err)

    check()


def test_fuzz_toplevel_junk(paths):
    @settings(max_examples=EXAMPLES, deadline=None, database=None)
    @given(argv=st.lists(st.one_of(TEXT, st.sampled_from(sorted({c.split()[0] for c in COMMANDS}))), max_size=4))
    def check(argv):
        argv, code, err = run_argv(argv, paths)
        COUNT["n"] += 1
        assert code in (0, 2) and "Traceback" not in err, (argv, code, err)
        if code == 2:
            assert err.count("\n") == 1, (argv, err)

    check()


@pytest.mark.parametrize("junk", ["\n", "a\rb", "x\u2028y", "\x0b"])
def test_a_line_break_in_an_argument_stays_one_line(paths, junk):
    """The fuzz found ``drake-ca demo '\\n'``: argparse quotes the unknown argument, so its
    newline split the error in two. The parser escapes it (``\\n``) instead."""
    argv, code, err = run_argv(["demo", junk], paths)
    assert code == 2 and err.count("\n") == 1 and err.endswith("\n"), (argv, err)
    assert len(err.splitlines()) == 1 and "unrecognized arguments" in err
