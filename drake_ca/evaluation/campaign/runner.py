"""The campaign driver: sample, hand chunks to Dask, write Parquet as results arrive, resume.

Layout of the output folder::

    campaign.json                    config, digest, provenance, one entry per run (wall time)
    offline_table.json               the per-angle offline optimum (when a case uses it)
    results/<policy>/<case>/part-<first>-<last>.parquet   one file per chunk

A chunk is a run of consecutive sample indices of one (case, policy) inside one aligned block
of ``chunk_size`` indices. Each file is written to a temporary name and renamed, so a file that
exists is complete; ``resume`` lists the files, and schedules only the samples no file holds
(a killed run loses at most its chunks in flight and duplicates nothing). Every result depends
only on (campaign seed, case, sample index) and the settings, never on the worker, the order or
the number of workers. Tasks are submitted with ``retries`` (an exception is retried on another
attempt; a worker that dies has its tasks rescheduled by the scheduler).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import time
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import atomic_path, write_json_atomic
from drake_ca.core.errors import check_range
from drake_ca.core.orca_rule import OrcaConfig
from drake_ca.core.paths import REPO_ROOT
from drake_ca.evaluation.campaign.config import CampaignConfig, Case, required_range_of
from drake_ca.evaluation.campaign.sampler import RStar, case_key, encounter_spec
from drake_ca.evaluation.mixed_pairs import PAIR_PRESETS, pair_model
from drake_ca.sim.campaign import run_task
from drake_ca.sim.campaign_rows import (
    RESULT_COLUMNS,
    RUN_DEPENDENT,
    CampaignSettings,
    CampaignTask,
    ModelPolicy,
    check_row,
)

TASK_RETRIES = 3


def code_version() -> str:
    """``git describe --always --dirty`` of the checkout, else the package version."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=12"],
                             cwd=REPO_ROOT, capture_output=True, text=True, timeout=10)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    from importlib.metadata import version

    return f"drake-ca {version('drake-ca')}"


def provenance(config: CampaignConfig) -> dict:
    """What produced a result: config digest, controller, model and classifier hashes, code."""
    try:
        model = str(config.model_path.relative_to(REPO_ROOT))
    except ValueError:
        model = str(config.model_path)
    return {
        "config_sha256": config.digest(), "config_file": config.source, "controller": config.controller,
        "model": model, "model_sha256": config.model_file.sha256, "flyability": config.flyability,
        "flyability_sha256": config.flyability_spec.strategy_sha256(),
        "code_version": code_version(),
    }


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def part_dir(out: Path, policy: str, case: Case) -> Path:
    return out / "results" / policy / f"{_slug(case.name)}-{case_key(case.name):08x}"


PART_RE = re.compile(r"^part-(\d+)-(\d+)\.parquet$")


def written_samples(directory: Path) -> set:
    """Sample indices held by the complete part files of one (case, policy)."""
    done = set()
    if directory.is_dir():
        for f in directory.iterdir():
            m = PART_RE.match(f.name)
            if m:
                done.update(range(int(m.group(1)), int(m.group(2)) + 1))
    return done


def plan_chunks(config: CampaignConfig, cases: list[Case], out: Path) -> list[tuple]:
    """``(case, policy, [indices])`` for every sample not yet written, chunked, interleaved by
    sample index across the cases (each case's first chunk, then each one's second, ...): a run
    stopped early holds the first samples of every case, so its report covers them all."""
    size = int(config.chunk_size)
    chunks = []
    for case in cases:
        for policy in case.policies:
            done = written_samples(part_dir(out, policy, case))
            todo = [i for i in range(case.samples) if i not in done]
            run: list = []
            for i in todo:
                if run and (i != run[-1] + 1 or i // size != run[0] // size):
                    chunks.append((case, policy, run))
                    run = []
                run.append(i)
            if run:
                chunks.append((case, policy, run))
    chunks.sort(key=lambda chunk: chunk[2][0] // size)  # stable: the cases' order within an index
    return chunks


def offline_table(config: CampaignConfig, out: Path) -> dict:
    """The per-angle offline optimum (``grid_optimum``), computed once and kept in ``out``."""
    path = out / "offline_table.json"
    key = {"points": config.offline.points, "angle_step_deg": config.offline.angle_step_deg,
           "model_free": True}
    if path.is_file():
        doc = json.loads(path.read_text())
        if doc.get("key") == key:
            return doc
    from drake_ca.evaluation.offline import grid_optimum

    step = config.offline.angle_step_deg
    angles = np.arange(step, 180.0 + 1e-9, step)
    rows = grid_optimum(angles, points=int(config.offline.points), refine_points=11)
    doc = {"key": key, "angles_deg": [r.angle_deg for r in rows], "strategy": [r.strategy for r in rows],
           "magnitude": [r.magnitude for r in rows], "r_star_m": [r.r_star_m for r in rows]}
    write_json_atomic(path, doc)
    return doc


def _table(rows: list[dict], meta: dict, columns: dict, check):
    import pyarrow as pa

    types = {"string": pa.string(), "float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_()}
    schema = pa.schema([pa.field(k, types[t]) for k, t in columns.items()],
                       metadata={"drake_ca": json.dumps(meta)})
    cols = {}
    for r in rows:
        check(r)
    for k in columns:
        vals = [r[k] for r in rows]
        if columns[k] == "float64":
            vals = [math.nan if v is None else float(v) for v in vals]
        cols[k] = vals
    return pa.Table.from_pydict(cols, schema=schema)


def write_part(directory: Path, rows: list[dict], meta: dict, *, columns: dict = RESULT_COLUMNS,
               check=check_row) -> Path:
    """Write one chunk's rows (temporary file, then rename): ``columns`` maps each column to its
    type (the pair campaign's :data:`RESULT_COLUMNS` by default), ``check`` validates a row."""
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: r["sample"])
    path = directory / f"part-{rows[0]['sample']:07d}-{rows[-1]['sample']:07d}.parquet"
    directory.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        pq.write_table(_table(rows, meta, columns, check), tmp)
    return path


def read_results(out, *, columns: dict = RESULT_COLUMNS):
    """All result rows of a campaign folder, as one ``pyarrow.Table`` (``columns``, by default
    :data:`drake_ca.sim.campaign_rows.RESULT_COLUMNS`; an empty table when none is written)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted(Path(out, "results").rglob("part-*.parquet"))
    if not files:
        return pa.table({k: [] for k in columns})
    return pa.concat_tables([pq.read_table(f) for f in files])


def _executor(workers, dask_local, dask_scheduler):
    from distributed import Client, LocalCluster

    if dask_scheduler is not None:
        return Client(dask_scheduler), None
    n = dask_local if dask_local is not None else (workers or os.cpu_count() or 1)
    check_range("workers", n, 1, 1024)
    cluster = LocalCluster(n_workers=int(n), threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=40)
    return Client(cluster), cluster


def run_chunks(chunks: list[tuple], *, task_of, run, finish, key_prefix: str, workers: int | None = None,
               dask_local: int | None = None, dask_scheduler: str | None = None, in_process: bool = False) -> None:
    """Fly ``chunks`` (``(case, policy, [indices])``, :func:`plan_chunks`) and hand each chunk's rows
    to ``finish(case, policy, rows)`` as it completes: ``run(task_of(case, policy, indices))`` on
    Dask workers (or in this process), a bounded window of tasks in flight, each with
    :data:`TASK_RETRIES` retries. Every campaign kind (pairs, traffic) runs through this."""
    if in_process:
        for case, policy, idx in chunks:
            finish(case, policy, run(task_of(case, policy, idx)))
        return
    if not chunks:
        return
    from distributed import as_completed

    client, cluster = _executor(workers, dask_local, dask_scheduler)
    try:
        # a bounded window of tasks in flight: the driver builds the next chunks' specs (r*
        # blocks) while the workers fly the current ones
        client.wait_for_workers(1)
        slots = 2 * max(1, sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values())) + 2
        pending = iter(chunks)
        futures: dict = {}
        queue = as_completed()

        def submit_next() -> None:
            item = next(pending, None)
            if item is None:
                return
            case, policy, idx = item
            key = f"{key_prefix}-{policy}-{case_key(case.name):08x}-{idx[0]}-{idx[-1]}"
            fut = client.submit(run, task_of(case, policy, idx), key=key, pure=False, retries=TASK_RETRIES)
            futures[fut] = (case, policy)
            queue.add(fut)

        for _ in range(slots):
            submit_next()
        for fut in queue:
            case, policy = futures.pop(fut)
            finish(case, policy, fut.result())
            submit_next()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def vehicle_models(cases) -> tuple:
    """``((preset, ModelPolicy), ...)`` of every preset the ``cases`` may fly (all of
    :data:`~drake_ca.evaluation.mixed_pairs.PAIR_PRESETS` for ``"mixed"``), each its own committed
    model, read once."""
    names = set()
    for case in cases:
        f = case.factors
        for v in (f.vehicle_a, f.vehicle_b) if f.vehicles else ():
            names.update(PAIR_PRESETS if v == "mixed" else (v,))
    return tuple((n, ModelPolicy(policy=pair_model(n).policy, config=pair_model(n).config))
                 for n in PAIR_PRESETS if n in names)


def campaign_settings(config: CampaignConfig, policy: str, controller: str, *,
                      network: ModelPolicy | None = None, cases=None) -> CampaignSettings:
    """What every flight of ``policy`` on ``controller`` shares in this campaign: the driver's, and
    what a test or a script that flies one sample as the campaign flies it calls (``network``: the
    model file's policy, read once; None reads it from the config's model file). The presets'
    models of the cases with vehicles come with them (:func:`vehicle_models`; ``cases``: the
    config's cases as the caller has them, None: expanded here)."""
    model = config.model_file
    if network is None:
        network = ModelPolicy(policy=model.policy, config=model.policy_config)
    return CampaignSettings(
        policy=policy, config=model.encounter, controller=controller, model_path=str(config.model_path),
        model=network, orca=OrcaConfig(), lead_time_s=config.lead_time_s, sensor_period_s=config.sensor_period_s,
        accuracy=config.accuracy, max_time_to_closest_s=config.max_time_to_closest_s,
        monitor_watch_s=config.monitor_watch_s,
        vehicle_models=vehicle_models(config.cases() if cases is None else cases))


def run_campaign(config: CampaignConfig, out, *, samples: int | None = None, workers: int | None = None,
                 dask_local: int | None = None, dask_scheduler: str | None = None,
                 resume: bool = False, progress: bool = True, in_process: bool = False) -> dict:
    """Run (or resume) a campaign into ``out``; returns the run summary (docs/campaign.md).

    ``in_process`` runs the tasks in this process without Dask (benchmarks, debugging).
    """
    out = Path(out)
    if samples is not None:
        check_range("samples", samples, 1, 10_000_000)
    cases = config.cases(samples)
    meta_path = out / "campaign.json"
    prov = provenance(config)
    if meta_path.is_file():
        doc = json.loads(meta_path.read_text())
        if not resume:
            raise ValueError(f"out={str(out)!r} already holds a campaign; pass --resume or use a new folder")
        if doc.get("provenance", {}).get("config_sha256") != prov["config_sha256"]:
            raise ValueError(f"out={str(out)!r} holds a campaign of another config; use a new folder")
    else:
        doc = {"config": config.to_dict(), "provenance": prov, "runs": []}
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.rglob(".*.tmp*"):
        stale.unlink(missing_ok=True)
    write_json_atomic(meta_path, doc)
    model = config.model_file  # read once, when the config was validated
    enc = model.encounter  # the model file's family (EncounterConfig() for sc/dc)
    need_offline = any("offline" in c.policies for c in cases)
    table = offline_table(config, out) if need_offline else None
    chunks = plan_chunks(config, cases, out)
    r_star = None
    if any(c.factors.detection == "multiple" for c in cases) and chunks:
        cfg = model.policy_config
        r_star = RStar(model.policy, cfg, config.flyability_spec.load(cfg))
    tables_r_req = {c.name: required_range_of(config, c.factors) for c in cases
                    if c.factors.detection == "r_req" and not c.factors.vehicles}
    # per (policy, controller): a case's controller factor, else the campaign's; the workers fly
    # the policy the driver read (they read no file)
    network = ModelPolicy(policy=model.policy, config=model.policy_config)
    settings = {(policy, ctrl): campaign_settings(config, policy, ctrl, network=network, cases=cases)
                for policy, ctrl in {(p, c.factors.controller or config.controller) for c in cases for p in c.policies}}
    meta = dict(prov)
    total = sum(len(ix) for _, _, ix in chunks)
    t0 = time.perf_counter()
    done = 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="enc", desc=config.name, smoothing=0.05)

    def task_of(case, policy, idx) -> CampaignTask:
        specs = [encounter_spec(config, case, i, enc, r_star, table, policy=policy,
                                required_range=tables_r_req.get(case.name)) for i in idx]
        return CampaignTask(settings=settings[(policy, case.factors.controller or config.controller)],
                            specs=tuple(specs))

    def finish(case, policy, rows):
        nonlocal done
        write_part(part_dir(out, policy, case), rows, dict(meta, case=case.name, policy=policy))
        done += len(rows)
        if bar is not None:
            bar.update(len(rows))

    try:
        run_chunks(chunks, task_of=task_of, run=run_task, finish=finish, key_prefix=f"campaign-{prov['config_sha256'][:10]}",
                   workers=workers, dask_local=dask_local, dask_scheduler=dask_scheduler, in_process=in_process)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    run = {"encounters": done, "wall_time_s": wall, "encounters_per_s": done / wall if wall > 0 else None,
           "workers": "in-process" if in_process else (dask_scheduler or dask_local or workers or os.cpu_count()),
           "resume": bool(resume), "samples_override": samples, "finished": time.strftime("%Y-%m-%dT%H:%M:%S")}
    doc["runs"].append(run)
    write_json_atomic(meta_path, doc)
    return {"out": str(out), "cases": len(cases), "chunks": len(chunks), **run,
            "provenance": prov}


__all__ = ["RESULT_COLUMNS", "RUN_DEPENDENT", "code_version", "offline_table", "plan_chunks",
           "provenance", "read_results", "run_campaign", "run_chunks", "write_part", "written_samples"]
