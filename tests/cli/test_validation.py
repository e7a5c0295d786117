"""Issue 10, items 4, 5, 6 and 9: bounded inputs, one-line errors, no silent acceptance.

Each test is a regression test of one reproduced defect: it failed (hang, traceback, exit 0
with a wrong or ignored input) before the fix. Inputs that would compute for long are cut
off by validation, so every test here is fast.
"""

from __future__ import annotations

import copy
import json
import time
from pathlib import Path

import numpy as np
import pytest

from drake_ca.cli import main as cli_main_module
from drake_ca.cli.main import main
from drake_ca.cli.util import describe_error, parse_angles, real_name
from drake_ca.core.errors import check_finite, check_int, check_number
from drake_ca.core.input_bounds import MAX_ANGLES, max_tolerance_m
from drake_ca.core.network_genome import topological_order
from drake_ca.core.network_io import load_network, network_from_document
from drake_ca.evaluation.generalisation import DEFAULT_POLICY
from drake_ca.learning.agent_config import AgentConfig, load_agent_config

ROOT = Path(__file__).resolve().parents[2]
POLICY = Path(DEFAULT_POLICY)  # the committed network, wherever the package keeps it


@pytest.fixture()
def files(tmp_path):
    """A file, a folder, and paths under a file."""
    afile = tmp_path / "afile"
    afile.write_text("x")
    adir = tmp_path / "adir"
    adir.mkdir()
    return tmp_path, afile, adir


def run(capsys, argv, *, max_s: float = 20.0):
    """``(status, stdout, stderr)`` of the CLI in process; it must not take long."""
    t0 = time.perf_counter()
    code = main([str(a) for a in argv])
    elapsed = time.perf_counter() - t0
    out, err = capsys.readouterr()
    assert elapsed < max_s, f"{argv} took {elapsed:.1f} s"
    return code, out, err


def assert_one_line(code, err, *needles, status=2):
    assert code == status, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err


# ---------------------------------------------------------------------------------------
# Item 4: unbounded inputs


@pytest.mark.parametrize(
    "argv,needles",
    [
        (["simulate", "--angle", "90", "--range", "10", "--strategy", "dc", "--magnitude", "30", "--t-end", "1e9"],
         ["--t-end", "(0, "]),
        (["simulate", "--angle", "90", "--range", "1e6", "--strategy", "dc", "--magnitude", "30"],
         ["--range", "(0, 200]"]),
        (["orca", "--angles", "90", "--range", "1e6"], ["--range", "200"]),
        (["orca", "--angles", "90", "--tol", "1e9"], ["--tol", "0.142"]),
        (["orca", "--angles", "90", "--time-horizon", "1e9"], ["--time-horizon"]),
        (["range", "--angles", "1:180:1e-4", "--strategy", "dc", "--magnitude", "30"], ["angles", str(MAX_ANGLES)]),
        (["range", "--angle", "90", "--strategy", "dc", "--magnitude", "30", "--tol", "1e9"], ["tol", "0.142"]),
        (["evaluate", "--angles", "1:180:1e-4", "--fidelity", "geometric"], [str(MAX_ANGLES)]),
        (["offline", "--angle", "90", "--tol", "1e9"], ["--tol", "0.142"]),
        (["offline", "--angle", "90", "--points", "100000000"], ["--points", "10001"]),
        (["offline", "--angle", "90", "--method", "nlopt", "--max-evals", "100000000"], ["--max-evals"]),
        (["classifier", "generate", "--samples", "100000000"], ["--samples", "1000000"]),
        (["train", "--population", "100000000", "--flyability", "none"], ["--population", "10000"]),
        (["train", "--generations", "100000000", "--flyability", "none"], ["--generations", "10000"]),
        (["train", "--workers", "100000", "--flyability", "none"], ["--workers", "256"]),
    ],
)
def test_unbounded_inputs_are_refused_at_once(capsys, argv, needles):
    code, out, err = run(capsys, argv, max_s=10.0)
    assert_one_line(code, err, *needles)
    assert out == ""


@pytest.mark.slow
def test_offline_tolerance_bound_keeps_the_right_optimum(capsys):
    # --tol 1e9 answered SC 1.46 m/s at 19.87 m instead of DC 7.1 deg at 15.10 m (defect 4).
    # Each r* is the feasible end of its bracket, in [true r*, true r* + tol], so the optimum
    # found with the largest allowed tolerance is within that tolerance of the 1 mm optimum.
    tol = max_tolerance_m()
    code, out, err = run(capsys, ["offline", "--angle", "90", "--points", "61", "--tol", tol, "--json"], max_s=60)
    assert code == 0, err
    coarse = json.loads(out)["r_star_m"]
    code, out, _ = run(capsys, ["offline", "--angle", "90", "--points", "61", "--json"], max_s=60)
    fine = json.loads(out)["r_star_m"]
    assert fine - 1e-3 - 1e-9 <= coarse <= fine + tol + 1e-9


def _network_doc():
    return json.loads(POLICY.read_text())


def _write(tmp_path, doc, name="net.json"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.slow
def test_network_with_200k_hidden_nodes_is_refused_at_load(tmp_path):
    doc = _network_doc()
    doc["nodes"] = doc["nodes"] + [{"id": 8 + i, "type": "hidden", "activation": "sigmoid"}
                                   for i in range(200_000)]
    path = _write(tmp_path, doc)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"at most 1008 \(1000 hidden\)"):
        load_network(path)
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.slow
def test_topological_order_is_linear_time():
    # 100k nodes without edges made the old sort-per-pop Kahn quadratic (it hung).
    n = 100_000
    t0 = time.perf_counter()
    order = topological_order(range(n), [])
    assert order == list(range(n))
    chain = topological_order(range(n), [(i, i + 1) for i in range(n - 1)])
    assert chain == list(range(n))
    assert time.perf_counter() - t0 < 2.0


def test_topological_order_still_refuses_cycles():
    with pytest.raises(ValueError, match=r"cycle through nodes \[1, 2\]"):
        topological_order([0, 1, 2], [(0, 1), (1, 2), (2, 1)])


# ---------------------------------------------------------------------------------------
# Item 5: tracebacks become one line with status 2


def test_deeply_nested_json_policy_is_one_line(capsys, tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    code, _, err = run(capsys, ["simulate", "--angle", "90", "--range", "10", "--policy", path])
    assert_one_line(code, err, "nested too deeply")


@pytest.mark.parametrize("exc,status,needle", [
    (MemoryError(), 2, "out of memory"),
    (RecursionError("maximum recursion depth exceeded"), 2, "nested too deeply"),
    (FileExistsError(17, "File exists", "/x/.best.json.tmp123.json"), 2, "/x/best.json"),
    (NotADirectoryError(20, "Not a directory", "/x/afile/y"), 2, "Not a directory"),
    (KeyError("rng_state"), 1, "internal error (KeyError)"),
    (TypeError("unsupported operand"), 1, "internal error (TypeError)"),
])
def test_top_level_maps_exceptions_to_one_line(capsys, monkeypatch, exc, status, needle):
    def boom(args):
        raise exc

    parser = cli_main_module.build_parser()
    args = parser.parse_args(["range", "--angle", "90", "--strategy", "dc", "--magnitude", "1"])
    args.func = boom
    monkeypatch.setattr(cli_main_module, "build_parser", lambda: _Fixed(args))
    monkeypatch.delenv("DRAKE_CA_TRACEBACK", raising=False)
    code, _, err = run(capsys, ["range"])
    assert_one_line(code, err, needle, status=status)
    assert ".tmp123" not in err


class _Fixed:
    def __init__(self, args):
        self.args = args

    def parse_args(self, argv):
        return self.args


@pytest.mark.parametrize("text,needle", [
    ('population = "100"', "population='100' is not an integer"),
    ("population = true", "population=True is not an integer"),
    ('weight_rate = "0.1"', "weight_rate='0.1' is not a number"),
    ("weight_rate_bounds = 0.1", "weight_rate_bounds=0.1 is not a pair"),
    ("max_hidden_nodes = 200000", "max_hidden_nodes=200000 is outside the allowed range [0, 1000]"),
    ("population = [", "is not valid TOML"),
])
def test_toml_field_of_wrong_type_is_one_line(capsys, tmp_path, text, needle):
    path = tmp_path / "agent.toml"
    path.write_text(text + "\n")
    code, _, err = run(capsys, ["train", "--config", path, "--flyability", "none", "--out", tmp_path / "run"])
    assert_one_line(code, err, needle)
    assert not (tmp_path / "run").exists()


def test_train_validates_flyability_before_any_work(capsys, tmp_path):
    out = tmp_path / "run"
    code, _, err = run(capsys, ["train", "--flyability", "/nonexistent", "--population", "2",
                                "--generations", "1", "--out", out], max_s=10)
    assert_one_line(code, err, "--flyability='/nonexistent' does not exist")
    assert not out.exists()


@pytest.mark.parametrize("command", [
    ["train", "--flyability", "none", "--population", "2", "--generations", "1"],
    ["demo"],
    ["evaluate", "--angles", "90", "--fidelity", "geometric"],
    ["diagram"],
    ["classifier", "fit"],
])
def test_out_that_is_a_file_or_under_a_file_is_refused_before_computing(capsys, files, command):
    _, afile, _ = files
    for out, needle in ((afile, "is a file; a folder is required"), (afile / "sub", "which is a file")):
        code, _, err = run(capsys, [*command, "--out", out], max_s=10)
        assert_one_line(code, err, "--out", needle)


def test_log_html_and_orca_out_under_a_file_are_refused(capsys, files):
    _, afile, adir = files
    sim = ["simulate", "--angle", "90", "--range", "10", "--strategy", "dc", "--magnitude", "30"]
    code, _, err = run(capsys, [*sim, "--log", afile / "x.csv"])
    assert_one_line(code, err, "--log", "which is a file")
    code, _, err = run(capsys, [*sim, "--html", adir])
    assert_one_line(code, err, "--html", "is a directory")
    code, _, err = run(capsys, ["orca", "--angles", "90", "--range", "10", "--out", afile / "o.json"])
    assert_one_line(code, err, "--out", "which is a file")


def test_diagram_negative_depth_is_one_line(capsys, tmp_path):
    code, _, err = run(capsys, ["diagram", "--depth", "-5", "--out", tmp_path / "d"])
    assert_one_line(code, err, "--depth=-5 is outside the allowed range [0, 100]")
    assert not (tmp_path / "d").exists()


# ---------------------------------------------------------------------------------------
# Item 6: silent acceptance


@pytest.mark.parametrize("edit,needle", [
    (lambda d: d["input_scaling"].update(position_bound_m=True), "input_scaling.position_bound_m=True is not a number"),
    (lambda d: d["input_scaling"].update(velocity_bound_m_s="40"), "is not a number"),
    (lambda d: d["edges"][0].update(weight="0.5"), "edge 0 field 'weight': '0.5' is not a number"),
    (lambda d: d["edges"][0].update(weight=True), "is not a number"),
    (lambda d: d["edges"][0].update(enabled=1), "is not a boolean"),
    (lambda d: d["nodes"][0].update(id=0.0), "is not an integer"),
    (lambda d: d["nodes"][0].update(type=3), "is not a string"),
    (lambda d: d.update(schema_version=True), "schema_version=True"),
    (lambda d: d.update(n_inputs=4.0), "n_inputs=4.0"),
    (lambda d: d["edges"][0].pop("weight"), "edge 0 has no 'weight' field"),
    (lambda d: d.update(edges={}), "must be JSON lists"),
])
def test_network_fields_have_exact_types(edit, needle):
    doc = _network_doc()
    network_from_document(copy.deepcopy(doc))  # the committed model loads
    edit(doc)
    with pytest.raises(ValueError) as info:
        network_from_document(doc)
    assert needle in str(info.value)


def test_cli_refuses_input_scaling_true(capsys, tmp_path):
    doc = _network_doc()
    doc["input_scaling"]["position_bound_m"] = True
    code, _, err = run(capsys, ["simulate", "--angle", "90", "--range", "10", "--policy", _write(tmp_path, doc)])
    assert_one_line(code, err, "input_scaling.position_bound_m=True")


def test_agent_config_has_exact_types():
    with pytest.raises(ValueError, match="population=True is not an integer"):
        AgentConfig(population=True)
    with pytest.raises(ValueError, match="weight_rate='0.1' is not a number"):
        AgentConfig.from_dict({"weight_rate": "0.1"})
    assert load_agent_config(ROOT / "training" / "agent.toml") == AgentConfig()


def test_classifier_predict_refuses_or_flags_outside_the_sampled_domain(capsys):
    base = ["classifier", "predict", "--strategy", "dc", "--magnitude", "10", "--json"]
    for extra, needle in ((["--speed", "1e9", "--tau", "1"], "v1_m_s (--speed)=1e+09 is outside the sampled domain"),
                          (["--speed", "16", "--tau", "1e9"], "tau_s (--tau)=1e+09 is outside the sampled domain")):
        code, out, err = run(capsys, [*base, *extra])
        assert_one_line(code, err, needle, "--extrapolate")
        assert out == ""
    code, out, _ = run(capsys, [*base, "--speed", "30", "--tau", "1", "--extrapolate"])
    assert code == 0 and json.loads(out)["extrapolated"] is True
    code, out, _ = run(capsys, [*base, "--speed", "16.67", "--tau", "1"])
    rec = json.loads(out)
    assert code == 0 and rec["extrapolated"] is False
    assert {"strategy", "v1_m_s", "magnitude", "tau_s", "role", "label", "prediction", "score",
            "score_meaning", "model", "features"} <= set(rec)


@pytest.mark.parametrize("strategy,role,needle", [("dc", "7", "--role=7 is not allowed for DC"),
                                                  ("dc", "1", "--role=1 is not allowed for DC"),
                                                  ("sc", "7", "--role=7 is not allowed for SC")])
def test_classifier_predict_refuses_a_wrong_role(capsys, strategy, role, needle):
    code, _, err = run(capsys, ["classifier", "predict", "--strategy", strategy, "--speed", "16", "--magnitude",
                                "1", "--tau", "1", "--role", role])
    assert_one_line(code, err, needle)


def test_evaluate_refuses_drake_angles_outside_angles(capsys, tmp_path):
    code, _, err = run(capsys, ["evaluate", "--angles", "10,20", "--drake-angles", "30", "--fidelity", "drake",
                                "--out", tmp_path / "ev"], max_s=10)
    assert_one_line(code, err, "--drake-angles: angle 30 deg is not one of --angles")
    assert not (tmp_path / "ev").exists()


@pytest.mark.parametrize("extra,needle", [
    (["--resume"], "--resume is not supported with --baseline neat-python"),
    (["--config", "training/agent_paper.toml"], "--config is not supported with --baseline neat-python"),
    (["--dask-local", "2"], "--dask-local is not supported"),
])
def test_neat_baseline_refuses_options_it_would_ignore(capsys, tmp_path, extra, needle):
    code, _, err = run(capsys, ["train", "--baseline", "neat-python", "--flyability", "none",
                                "--out", tmp_path / "n", *extra])
    assert_one_line(code, err, needle)


def test_neat_baseline_passes_workers_through(capsys, monkeypatch, tmp_path):
    seen = {}
    monkeypatch.setattr("drake_ca.cli.train.train_neat", lambda **kw: seen.update(kw) or {"ok": True})
    code, _, err = run(capsys, ["train", "--baseline", "neat-python", "--flyability", "none", "--workers", "2",
                                "--out", tmp_path / "n", "--json"])
    assert code == 0, err
    assert seen["workers"] == 2


# ---------------------------------------------------------------------------------------
# Item 9: messages


def test_messages_name_the_setting_never_a_numpy_repr():
    with pytest.raises(ValueError) as info:
        check_finite("angle_deg", np.array([np.inf]))
    assert str(info.value) == "angle_deg=inf is not finite; a finite number is required"
    with pytest.raises(ValueError) as info:
        parse_angles("1,inf")
    assert "array(" not in str(info.value) and "angle_deg=inf" in str(info.value)
    with pytest.raises(ValueError, match=r"n=2.0 is not an integer; an integer in \[0, 5\] is required"):
        check_int("n", 2.0, 0, 5)
    with pytest.raises(ValueError, match=r"w='0.5' is not a number; a number in \[-1, 1\] is required"):
        check_number("w", "0.5", -1, 1)


def test_messages_never_name_a_temporary_file():
    assert real_name("/r/.best.json.tmp4242.json") == "/r/best.json"
    assert real_name("/r/.history.csv.tmp7.csv") == "/r/history.csv"
    assert real_name("/r/best.json") == "/r/best.json"
    msg = describe_error(PermissionError(13, "Permission denied", "/r/.best.json.tmp4242.json"))
    assert msg == "Permission denied: '/r/best.json'"
    msg = describe_error(ValueError("cannot write /r/.gen_3.json.tmp99.json now"))
    assert msg == "cannot write /r/gen_3.json now"


@pytest.mark.parametrize("argv_tail,option", [
    (["simulate", "--angle", "90", "--range", "10", "--policy"], "--policy"),
    (["evaluate", "--angles", "90", "--fidelity", "geometric", "--policy"], "--policy"),
    (["demo", "--policy"], "--policy"),
    (["train", "--flyability", "none", "--config"], "--config"),
])
def test_a_directory_passed_as_a_file_says_so(capsys, files, argv_tail, option):
    _, _, adir = files
    code, _, err = run(capsys, [*argv_tail, adir])
    assert_one_line(code, err, option, "is a directory")
