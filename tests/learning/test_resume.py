"""Resume: a kill at every write leaves a folder that resume completes to exactly the files of
an uninterrupted run; checkpoints record what the fitness meant and resume refuses otherwise."""

import itertools
import json
import shutil
from decimal import Decimal
from pathlib import Path

import matplotlib
import pytest

from drake_ca.cli.main import main
from drake_ca.core import atomic
from drake_ca.core.detection import SearchConfig
from drake_ca.learning import checkpoint, evolution, fitness, training
from drake_ca.learning.agent import AgentConfig
from drake_ca.learning.evolution import run_agent
from drake_ca.learning.training import RminTieBreakFitness, train

matplotlib.use("Agg")

# The run: population 6, 3 generations, seed 1 (no classifier: fast; the files and
# the write sequence are the same with one).
RUN = dict(seed=1, population=6, generations=3, flyability="none", progress=False)


class Killed(BaseException):
    """Stands for SIGKILL: not an Exception, so no handler in the package catches it."""


@pytest.fixture(autouse=True)
def fake_clock(monkeypatch):
    """Wall times from a counter: two runs then write byte-identical files."""
    counter = itertools.count()
    monkeypatch.setattr(evolution, "_clock", lambda: float(next(counter)))


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def expected(reference, folder: Path) -> dict[str, bytes]:
    """The reference run's files as written into ``folder`` (run.json names its folder)."""
    files = dict(reference[1])
    files["run.json"] = files["run.json"].replace(str(reference[0]).encode(), str(folder).encode())
    return files


def count_writes(monkeypatch) -> list[Path]:
    written = []
    real = atomic._commit

    def commit(tmp, path):
        real(tmp, path)
        written.append(Path(path))

    monkeypatch.setattr(atomic, "_commit", commit)
    return written


def kill_at_write(monkeypatch, k: int) -> None:
    """Let k writes through; at write k leave the temporary file a SIGKILL would leave (under
    another pid, so no cleanup of this process removes it) and die before the rename."""
    real = atomic._commit
    done = [0]

    def commit(tmp, path):
        if done[0] == k:
            shutil.copy(tmp, tmp.with_name(tmp.name.replace(".tmp", ".tmp9", 1)))
            raise Killed
        done[0] += 1
        real(tmp, path)

    monkeypatch.setattr(atomic, "_commit", commit)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run: its files and the sequence of its writes."""
    mp = pytest.MonkeyPatch()
    counter = itertools.count()
    mp.setattr(evolution, "_clock", lambda: float(next(counter)))
    folder = tmp_path_factory.mktemp("ref") / "run"
    written = count_writes(mp)
    summary = train(out_dir=folder, **RUN)
    mp.undo()
    return folder, snapshot(folder), [str(p.relative_to(folder)) for p in written], summary


@pytest.mark.slow
def test_reference_writes_every_final_file(reference):
    folder, files, written, summary = reference
    final = {"best.json", "history.csv", "run.json", "convergence.png", "best_topology.png"}
    assert final <= set(files) and final <= set(written)
    assert [f"checkpoints/gen_{g:04d}.json" for g in range(3)] == [w for w in written if w.startswith("checkpoints")]
    assert not [f for f in files if atomic.TEMP_PATTERN.match(Path(f).name)]
    assert summary["generations"] == 3
    assert json.loads(files["run.json"])["wall_time_s"] == 3.0  # one tick per generation


@pytest.mark.slow
def test_kill_at_every_write_then_resume_equals_uninterrupted(reference, tmp_path, monkeypatch):
    _, ref_files, written, _ = reference
    folder = tmp_path / "run"
    ref_files = expected(reference, folder)
    for k in range(len(written) + 1):  # k == len: killed after the last write (nothing to redo)
        shutil.rmtree(folder, ignore_errors=True)
        kill_at_write(monkeypatch, k)
        if k < len(written):
            with pytest.raises(Killed):
                train(out_dir=folder, **RUN)
        else:
            train(out_dir=folder, **RUN)
        monkeypatch.setattr(atomic, "_commit", lambda tmp, path: atomic.os.replace(tmp, path))
        summary = train(out_dir=folder, resume=True, **RUN)
        got = snapshot(folder)
        assert got == ref_files, f"kill at write {k} ({written[k] if k < len(written) else 'end'})"
        assert json.loads(got["run.json"]) == summary and summary["fitness"] == reference[3]["fitness"]


@pytest.mark.slow
def test_kill_after_last_checkpoint_rewrites_stale_results(reference, tmp_path, monkeypatch):
    """The issue's case: killed between the final checkpoint and history.csv."""
    _, ref_files, written, summary = reference
    k = written.index("checkpoints/gen_0002.json") + 1
    folder = tmp_path / "run"
    kill_at_write(monkeypatch, k)
    with pytest.raises(Killed):
        train(out_dir=folder, **RUN)
    assert len((folder / "history.csv").read_text().splitlines()) == 3  # header + 2 of 3 rows
    monkeypatch.undo()
    ticks = itertools.count()
    monkeypatch.setattr(evolution, "_clock", lambda: float(next(ticks)))
    train(out_dir=folder, resume=True, **RUN)
    assert (folder / "history.csv").read_bytes() == ref_files["history.csv"]
    assert (folder / "best.json").read_bytes() == ref_files["best.json"]
    assert json.loads((folder / "best.json").read_text())["metadata"]["fitness"] == summary["fitness"]


# ---- provenance -----------------------------------------------------------------------


def copy_run(reference, tmp_path) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(reference[0], dst)
    return dst


def test_checkpoint_records_provenance(reference):
    doc = json.loads(reference[1]["checkpoints/gen_0002.json"])
    prov = doc["provenance"]
    assert prov["flyability_sha256"] == "none"
    assert prov["fitness_version"] == training.FITNESS_VERSION
    assert prov["angles_deg"] == [float(a) for a in fitness.TRAINING_ANGLES_DEG]
    assert prov["objective"]["mean_range_weight"] == doc["config"]["mean_range_weight"]
    assert prov["config_sha256"] == checkpoint.config_sha256(AgentConfig.from_dict(doc["config"]))
    assert doc["config"]["population"] == 6


def on_nanometre_grid(x: float) -> bool:
    return x == float(Decimal(repr(x)).quantize(Decimal("1e-9")))


def test_run_files_record_the_objective_at_its_resolution(reference):
    files, summary = reference[1], reference[3]
    best = json.loads(files["best.json"])["metadata"]
    assert best["objective"] == "R_min + 0.03 x mean r* (m), minimised"  # training/agent.toml: 0.03
    assert best["fitness"] == summary["fitness"]
    assert all(on_nanometre_grid(summary[k]) for k in ("fitness", "r_min_m", "mean_r_star_m"))
    doc = json.loads(files["checkpoints/gen_0002.json"])
    assert all(on_nanometre_grid(f) for f in doc["fitness"])
    assert summary["provenance"] == doc["provenance"]  # one builder for both files


def test_resume_of_a_checkpoint_with_the_former_objective_is_refused(reference, tmp_path, capsys):
    """Checkpoints written before the rounding (fitness version 1, the former name) hold
    unrounded values: resume names the difference in one line instead of mixing them."""
    out = copy_run(reference, tmp_path)
    path = out / "checkpoints" / "gen_0002.json"
    doc = json.loads(path.read_text())
    doc["provenance"].update(fitness="RminFitness: R_min + mean_range_weight x mean r* (m), minimised",
                             fitness_version=1)
    path.write_text(json.dumps(doc))
    argv = ["train", "--population", "6", "--generations", "3", "--seed", "1", "--no-progress",
            "--flyability", "none", "--out", str(out), "--resume"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "checkpoint's fitness is 'RminFitness" in err[0], err


def test_resume_with_other_flyability_is_refused(reference, tmp_path, capsys):
    """The issue: --flyability none, then --flyability default --resume."""
    out = copy_run(reference, tmp_path)
    before = snapshot(out)
    argv = ["train", "--population", "6", "--generations", "3", "--seed", "1", "--no-progress",
            "--out", str(out), "--resume", "--flyability", "default"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "flyability_sha256" in err[0], err
    assert snapshot(out) == before  # nothing rewritten


def test_flyability_hash_is_of_the_model_files(tmp_path):
    from drake_ca.flyability.store import DEFAULT_MODELS_DIR, ModelFileError

    digest = training.flyability_sha256("classifier")
    assert len(digest) == 64 and training.flyability_sha256(str(DEFAULT_MODELS_DIR)) == digest
    models = tmp_path / "models"
    shutil.copytree(DEFAULT_MODELS_DIR, models)
    assert training.flyability_sha256(str(models)) == digest
    meta = json.loads((models / "flyability_sc.json").read_text())
    meta["note"] = "edited"
    (models / "flyability_sc.json").write_text(json.dumps(meta))
    assert training.flyability_sha256(str(models)) != digest
    with pytest.raises(ModelFileError, match="nonexistent"):
        training.flyability_sha256("/nonexistent")


@pytest.mark.parametrize("change,field", [
    (dict(angles_deg=(10.0, 90.0)), "angles_deg"),
    (dict(search=SearchConfig(tol_m=0.01)), "objective"),
])
def test_resume_with_other_fitness_is_refused(reference, tmp_path, change, field):
    out = copy_run(reference, tmp_path)
    cfg = training.load_agent_config(training.DEFAULT_AGENT_TOML, population=6, generations=3, seed=1)
    fitness = RminTieBreakFitness(flyability="none", mean_range_weight=cfg.mean_range_weight, **change)
    with pytest.raises(ValueError, match=f"checkpoint's {field} is") as exc:
        run_agent(cfg, fitness, out_dir=out, resume=True, progress=False)
    assert "\n" not in str(exc.value)


def test_resume_with_other_fitness_version_is_refused(reference, tmp_path, monkeypatch):
    out = copy_run(reference, tmp_path)
    monkeypatch.setattr(fitness, "FITNESS_VERSION", fitness.FITNESS_VERSION + 1)
    with pytest.raises(ValueError, match="fitness_version"):
        train(out_dir=out, resume=True, **RUN)


def test_resume_with_other_objective_weight_is_refused(reference, tmp_path):
    out = copy_run(reference, tmp_path)
    cfg = training.load_agent_config(training.DEFAULT_AGENT_TOML, population=6, generations=3, seed=1)
    other = AgentConfig.from_dict({**cfg.to_dict(), "mean_range_weight": cfg.mean_range_weight + 0.5})
    fitness = RminTieBreakFitness(flyability="none", mean_range_weight=other.mean_range_weight)
    with pytest.raises(ValueError, match="mean_range_weight"):
        run_agent(other, fitness, out_dir=out, resume=True, progress=False)


def test_all_checkpoints_unreadable_is_refused(reference, tmp_path, capsys):
    out = copy_run(reference, tmp_path)
    for p in (out / "checkpoints").glob("gen_*.json"):
        p.write_text('{"half": ')
    before = snapshot(out)
    with pytest.raises(ValueError, match="none of the 3 checkpoints"):
        train(out_dir=out, resume=True, **RUN)
    assert snapshot(out) == before  # best.json and the rest untouched


@pytest.mark.slow
def test_newest_unreadable_checkpoint_falls_back(reference, tmp_path):
    out = copy_run(reference, tmp_path)
    (out / "checkpoints" / "gen_0002.json").write_text("{")
    train(out_dir=out, resume=True, **RUN)
    assert snapshot(out) == expected(reference, out)


@pytest.mark.parametrize("edit,needle", [
    (lambda d: d.pop("rng_state"), "'rng_state' is missing"),
    (lambda d: d.update(rng_state=[1, 2]), "'rng_state' has the wrong type"),
    (lambda d: d.update(rng_state={"bit_generator": "PCG64"}), "malformed"),
    (lambda d: d.update(population=d["population"][:2]), "population=6"),
    (lambda d: d.update(schema_version=1), "version-2"),
    (lambda d: d.pop("provenance"), "'provenance' is missing"),
])
def test_malformed_checkpoint_is_a_one_line_error(reference, tmp_path, capsys, edit, needle):
    out = copy_run(reference, tmp_path)
    path = out / "checkpoints" / "gen_0002.json"
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    argv = ["train", "--population", "6", "--generations", "3", "--seed", "1", "--no-progress",
            "--flyability", "none", "--out", str(out), "--resume"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
