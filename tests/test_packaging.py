"""Packaging: the scikit-learn rule, the models as package data (wheel), models replaced
together, malformed sidecars, and outputs that never overwrite committed files by default."""

import csv
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import tomllib

from drake_ca.cli.main import build_parser
from drake_ca.cli.main import main as cli_main
from drake_ca.core import atomic, paths
from drake_ca.flyability import store
from drake_ca.flyability.fit import fit
from drake_ca.flyability.predict import FlyabilityModel
from drake_ca.flyability.samples import DEFAULT_DATA_DIR
from drake_ca.flyability.store import DEFAULT_MODELS_DIR, ModelFileError, models_sha256

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
CLASSIFIER_FILES = ("flyability_dc.skops", "flyability_dc.json", "flyability_sc.skops",
                    "flyability_sc.json", "metrics.json")


# ---- scikit-learn: one tested compatibility rule, and the declared range agrees ---------------


@pytest.mark.parametrize("trained,running,ok", [
    ("1.9.1", "1.9.1", True), ("1.9.0", "1.9.1", True), ("1.9.1", "1.9.3rc1", True),
    ("1.8.2", "1.9.1", False), ("1.10.0", "1.1.0", False), ("2.9.1", "1.9.1", False),
    (None, "1.9.1", False), ("garbage", "1.9.1", False),
])
def test_sklearn_rule_is_same_major_minor(trained, running, ok):
    assert store.sklearn_compatible(trained, running) is ok


def test_load_applies_the_rule(monkeypatch):
    import sklearn

    meta = store.read_sidecar(DEFAULT_MODELS_DIR / "flyability_dc.json")
    path = DEFAULT_MODELS_DIR / meta["model_file"]
    major, minor = sklearn.__version__.split(".")[:2]
    store.load_model_file(path, {**meta, "versions": {"scikit-learn": f"{major}.{minor}.99"}})
    with pytest.raises(ModelFileError, match="same major.minor"):
        store.load_model_file(path, {**meta, "versions": {"scikit-learn": f"{major}.{int(minor) - 1}.0"}})
    with pytest.warns(UserWarning, match="same major.minor"):
        store.load_model_file(path, {**meta, "versions": {"scikit-learn": "0.1"}},
                              allow_version_mismatch=True)


def test_declared_sklearn_range_is_what_the_committed_models_load_with():
    from packaging.requirements import Requirement
    from packaging.version import Version

    req = next(Requirement(r) for r in PYPROJECT["project"]["dependencies"]
               if Requirement(r).name == "scikit-learn")
    for strategy in ("dc", "sc"):
        trained = Version(store.read_sidecar(DEFAULT_MODELS_DIR / f"flyability_{strategy}.json")
                          ["versions"]["scikit-learn"])
        assert trained in req.specifier
        nxt = Version(f"{trained.major}.{trained.minor + 1}.0")
        prev = Version(f"{trained.major}.{trained.minor - 1}.99") if trained.minor else None
        assert nxt not in req.specifier  # a release the rule refuses must not be installable
        assert prev is None or prev not in req.specifier
        assert store.sklearn_compatible(str(trained), f"{trained.major}.{trained.minor}.0")


def test_pyrvo_is_in_the_test_extra():
    assert any(r.startswith("pyrvo") for r in PYPROJECT["project"]["optional-dependencies"]["test"])


# ---- the committed models as package data ---------------------------------------------------


def test_models_dir_is_the_checkout_else_the_package(monkeypatch, tmp_path):
    assert paths.MODELS_DIR == ROOT / "training" / "models"
    assert paths.PACKAGE_MODELS_DIR.resolve() == paths.MODELS_DIR.resolve()  # the symlink
    monkeypatch.setattr(paths, "TRAINING_DIR", tmp_path / "no-checkout")
    assert paths._models_dir() == paths.PACKAGE_MODELS_DIR


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(ROOT)],
                   check=True, capture_output=True, timeout=600)
    (whl,) = out.glob("drake_ca-*.whl")
    return whl


@pytest.mark.slow
def test_wheel_carries_the_committed_models(wheel):
    from drake_ca.evaluation.generalisation import DEFAULT_POLICY

    needed = [DEFAULT_POLICY, DEFAULT_POLICY.with_name("agent_history.csv"),
              *(DEFAULT_MODELS_DIR / name for name in CLASSIFIER_FILES)]
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        for path in needed:
            rel = path.resolve().relative_to((ROOT / "training" / "models").resolve())
            member = f"drake_ca/data/models/{rel.as_posix()}"
            assert member in names, member
            assert zf.read(member) == path.read_bytes(), member
    assert not [n for n in names if atomic.TEMP_PATTERN.match(Path(n).name)]


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("DRAKE_CA_WHEEL_TEST") == "0", reason="DRAKE_CA_WHEEL_TEST=0")
def test_wheel_in_a_fresh_venv_runs_the_demo(tmp_path):
    """.ci/wheel_smoke.sh: pip wheel, a fresh venv, `drake-ca demo` outside the checkout (~70 s
    with pip's cache; needs the package index; DRAKE_CA_WHEEL_TEST=0 skips it)."""
    done = subprocess.run(["bash", str(ROOT / ".ci" / "wheel_smoke.sh"), str(tmp_path)],
                          capture_output=True, text=True, timeout=1500,
                          env={**os.environ, "PYTHON": sys.executable})
    assert done.returncode == 0, done.stderr[-3000:]
    assert "no collision" in done.stdout


# ---- classifier files replaced together -----------------------------------------------------


def small_data(folder: Path, rows: int = 160) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for strategy in ("dc", "sc"):
        with open(DEFAULT_DATA_DIR / f"flyability_{strategy}.csv", newline="") as fh:
            lines = list(csv.reader(fh))
        with open(folder / f"flyability_{strategy}.csv", "w", newline="") as fh:
            csv.writer(fh).writerows(lines[: rows + 1])
    return folder


@pytest.fixture(scope="module")
def refit(tmp_path_factory):
    """A second, different model set (fitted on a sample of the data)."""
    models = tmp_path_factory.mktemp("refit")
    fit(small_data(tmp_path_factory.mktemp("data")), models, seed=1)
    return models


@pytest.mark.slow
def test_group_replace_is_all_or_nothing_at_every_rename(refit, tmp_path, monkeypatch):
    old = tmp_path / "models"
    shutil.copytree(DEFAULT_MODELS_DIR, old)
    old_digest, new_digest = models_sha256(old), models_sha256(refit)
    assert old_digest != new_digest
    real = atomic._commit
    for k in range(len(CLASSIFIER_FILES) + 1):  # the journal, then each rename
        shutil.rmtree(old)
        shutil.copytree(DEFAULT_MODELS_DIR, old)
        done = [0]

        def commit(tmp, path, k=k, done=done):
            if done[0] == k:
                raise KeyboardInterrupt  # killed here
            done[0] += 1
            real(tmp, path)

        monkeypatch.setattr(atomic, "_commit", commit)
        with pytest.raises(KeyboardInterrupt):
            with atomic.atomic_group(old) as stage:
                for name in CLASSIFIER_FILES:
                    shutil.copy(refit / name, stage(name))
        monkeypatch.setattr(atomic, "_commit", real)
        FlyabilityModel.load(old)  # a reader finishes a committed group first
        assert models_sha256(old) == (old_digest if k == 0 else new_digest), k
        for name in CLASSIFIER_FILES:
            src = DEFAULT_MODELS_DIR if k == 0 else refit
            assert (old / name).read_bytes() == (src / name).read_bytes(), (k, name)
        assert not (old / atomic.GROUP_JOURNAL).exists()
        assert not [p for p in old.iterdir() if atomic.TEMP_PATTERN.match(p.name)], k


@pytest.mark.slow
def test_fit_killed_before_its_commit_keeps_the_old_set(tmp_path, monkeypatch):
    old = tmp_path / "models"
    shutil.copytree(DEFAULT_MODELS_DIR, old)
    before = {p.name: p.read_bytes() for p in old.iterdir() if p.is_file()}

    def killed(tmp, path):
        raise KeyboardInterrupt

    monkeypatch.setattr(atomic, "_commit", killed)
    with pytest.raises(KeyboardInterrupt):
        fit(small_data(tmp_path / "data"), old, seed=2, strategies=("dc",))
    assert {p.name: p.read_bytes() for p in old.iterdir() if p.is_file()} == before


# ---- malformed sidecars: one line, exit 2 ---------------------------------------------------


@pytest.mark.parametrize("edit,needle", [
    (lambda m: m.pop("model_file"), "field 'model_file' is missing"),
    (lambda m: m.pop("features"), "field 'features' is missing"),
    (lambda m: m.update(model_file=7), "'model_file' must be a JSON str"),
    (lambda m: m.update(versions="1.9.1"), "'versions' must be a JSON dict"),
    (lambda m: m.update(features="magic"), "features='magic'"),
    (lambda m: m.update(model_file="../flyability_sc.skops"), "must be a file name"),
    (lambda m: m.update(model_file="absent.skops"), "absent.skops"),
    (lambda m: m.update(model_sha256="0" * 64), "does not match"),
    ("[1, 2]", "must hold a JSON object"),
    ('{"model_file": ', "not readable JSON"),
    ("DIR", "is a folder, not a file"),
])
def test_malformed_sidecar_is_a_one_line_error(tmp_path, capsys, edit, needle):
    models = tmp_path / "models"
    shutil.copytree(DEFAULT_MODELS_DIR, models)
    side = models / "flyability_dc.json"
    if edit == "DIR":
        side.unlink()
        side.mkdir()
    elif isinstance(edit, str):
        side.write_text(edit)
    else:
        meta = json.loads(side.read_text())
        edit(meta)
        side.write_text(json.dumps(meta))
    with pytest.raises(ModelFileError, match=needle.replace("(", r"\(").replace("[", r"\[")):
        FlyabilityModel.load(models)
    argv = ["classifier", "predict", "--strategy", "dc", "--speed", "16.67", "--magnitude", "10",
            "--tau", "1.0", "--models", str(models)]
    assert cli_main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0] and "Traceback" not in err[0], err


# ---- fit and evaluate write to working folders by default -----------------------------------


def test_fit_and_evaluate_default_to_working_folders():
    parser = build_parser()
    fit_out = Path(parser.parse_args(["classifier", "fit"]).out)
    eval_out = Path(parser.parse_args(["evaluate"]).out)
    committed = {(ROOT / "training" / "models").resolve(), (ROOT / "training" / "report").resolve(),
                 paths.MODELS_DIR.resolve()}
    for out in (fit_out, eval_out):
        assert not out.is_absolute() and (ROOT / out).resolve() not in committed, out
        assert not (ROOT / out).resolve().is_relative_to((ROOT / "training").resolve())
    # the flags still work: an explicit --out is taken as given
    assert parser.parse_args(["classifier", "fit", "--out", "training/models"]).out == "training/models"
    assert parser.parse_args(["evaluate", "--out", "training/report"]).out == "training/report"
    ignored = (ROOT / ".gitignore").read_text().split()
    assert f"{fit_out}/" in ignored and f"{eval_out}/" in ignored
