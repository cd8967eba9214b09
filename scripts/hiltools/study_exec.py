"""``hil sweep STUDY.toml``: runs a study's runs on an executor, resumably, and writes its table.

Executors: a local process pool (default, all cores) or Dask distributed (``--scheduler tcp://HOST:8786``, or
``--dask-local N`` for a LocalCluster of N single-threaded worker processes). The same function
(study_run.execute_many) runs a batch of runs on either, so the study file does not change with the executor.

The results folder holds ``runs.jsonl``: one line per finished run (its row and its small trajectory), appended
and flushed as runs finish. A rerun reads it first and skips every run whose key is already there (a killed
study loses at most the runs under way). Rows made by other binaries are refused, as are workers whose binaries
differ from the client's. At the end the rows, in the plan's order, become ``table.parquet`` and ``table.csv``,
the trajectories ``trajectories.parquet``, and study_report writes the summary and the plots.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import csv
import importlib
import json
import math
import os
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from . import lcmtypes, study, study_run
from .study_run import BinaryMismatch, RunResult, RunTask

ROWS_NAME = "runs.jsonl"
PLAN_NAME = "plan.json"
TABLE_PARQUET = "table.parquet"
TABLE_CSV = "table.csv"
TRAJ_PARQUET = "trajectories.parquet"


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a study (parameter grid or Monte Carlo) of SIL or HIL runs; table, summary, plots",
        description="Runs every run of a study file (docs/studies.md): a base scenario with plant, controller and "
        "scenario parameters as grids or distributions (Latin hypercube or Sobol). One row per run in "
        "table.parquet and table.csv, summary.md/json and plots in the results folder. Resumable: finished runs "
        "(by the hash of their parameters) are skipped.",
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="the study file (e.g. studies/shootout_mc.toml)")
    p.add_argument(
        "--out", type=Path, default=None, help="results folder (default: results/study-<name>/; rerun to resume)"
    )
    p.add_argument(
        "--build-dir",
        type=Path,
        default=None,
        help="build tree with bin/tank-sil (HIL: tank-plant, tank-controller) (default: $TANK_BUILD_DIR or build/)",
    )
    p.add_argument("--hil", action="store_true", help="run each run over CAN in lockstep (hil run, sandboxed)")
    p.add_argument("--jobs", type=int, default=None, help="local pool: worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler, e.g. tcp://HOST:8786")
    p.add_argument("--dask-local", type=int, default=None, metavar="N", help="start a Dask LocalCluster of N workers")
    p.add_argument("--batch", type=int, default=None, help="runs per task sent to a worker (default: automatic)")
    p.add_argument("--fresh", action="store_true", help="discard the results folder's finished runs first")
    p.add_argument("--limit", type=int, default=None, help="run at most this many of the runs still to do, then stop")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--no-plots", action="store_true", help="table and summary only")
    p.add_argument("--plan", action="store_true", help="print the runs and their parameters, run nothing")


def _say(text: str) -> None:
    print(f"hil sweep: {text}", file=sys.stderr, flush=True)


# ---- the results folder ---------------------------------------------------------------------------------------


def read_rows(path: Path) -> dict[str, dict[str, Any]]:
    """key -> {"row", "trajectory"} of the finished runs in runs.jsonl (a torn last line is ignored)."""
    out: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return out
    with path.open() as f:
        for line in f:
            try:
                item = json.loads(line)
            except json.JSONDecodeError:
                continue  # the line a killed study was writing
            out[item["row"]["key"]] = item
    return out


def check_old_rows(done: dict[str, dict[str, Any]], binaries: dict[str, str], out: Path) -> None:
    for item in done.values():
        row = item["row"]
        for name, digest in binaries.items():
            if row.get(f"sha256_{name}") != digest:
                raise study.StudyError(
                    f"{out / ROWS_NAME}: run {row.get('run')} was made by another {name} "
                    f"({str(row.get(f'sha256_{name}'))[:12]}, now {digest[:12]}); a table mixes no binaries: "
                    "rerun with --fresh to discard those runs, or give another --out"
                )


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Every column, in first-seen order over the rows (the rows in run order)."""
    seen: dict[str, None] = {}
    for r in rows:
        for k in r:
            seen.setdefault(k, None)
    return list(seen)


def write_table(rows: list[dict[str, Any]], out: Path) -> list[str]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = columns(rows)
    arrays = {}
    for c in cols:
        values = [r.get(c) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds <= {int, float} and float in kinds:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else str(v) for v in values]
        arrays[c] = pa.array(values)
    table = pa.table(arrays)
    pq.write_table(table, out / TABLE_PARQUET, compression="zstd")
    with (out / TABLE_CSV).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in cols])
    return cols


def write_trajectories(items: list[tuple[int, dict[str, list[float]]]], out: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    f32 = pa.list_(pa.float32())
    table = pa.table(
        {
            "run": pa.array([i for i, _ in items], pa.int64()),
            "t": pa.array([tr.get("t", []) for _, tr in items], f32),
            "h2": pa.array([tr.get("h2", []) for _, tr in items], f32),
            "h1": pa.array([tr.get("h1", []) for _, tr in items], f32),
        }
    )
    pq.write_table(table, out / TRAJ_PARQUET, compression="zstd")


# ---- executors ------------------------------------------------------------------------------------------------


def _batches(tasks: list[RunTask], size: int) -> list[list[RunTask]]:
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


def local_pool(tasks: list[RunTask], jobs: int, batch: int) -> Iterator[list[RunResult]]:
    if jobs == 1:
        for b in _batches(tasks, batch):
            yield study_run.execute_many(b)
        return
    with cf.ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(study_run.execute_many, b) for b in _batches(tasks, batch)]
        try:
            for fut in cf.as_completed(futures):
                yield fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def dask_executor(
    tasks: list[RunTask], scheduler: str | None, local_workers: int | None, batch: int, build_dir: Path, hil: bool
) -> Iterator[list[RunResult]]:
    # distributed's own annotations leave its constructors untyped; it is used through Any here.
    dd: Any = importlib.import_module("distributed")
    Client, LocalCluster, as_completed = dd.Client, dd.LocalCluster, dd.as_completed
    cluster = None
    if local_workers is not None:
        cluster = LocalCluster(
            n_workers=local_workers, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
        )
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout="30s")
    try:
        want = study_run.binary_hashes(build_dir, hil)
        have: dict[str, Any] = client.run(_worker_hashes, str(build_dir), hil)
        good = [w for w, h in have.items() if h == want]
        bad = {w: h for w, h in have.items() if h != want}
        for w, h in bad.items():
            _say(f"refused worker {w}: its binaries differ from the client's ({h}); it gets no runs")
        if not good:
            raise BinaryMismatch(f"no Dask worker has the client's binaries ({want}); workers: {have}")
        futures = [client.submit(study_run.execute_many, b, pure=False, workers=good) for b in _batches(tasks, batch)]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _worker_hashes(build_dir: str, hil: bool) -> dict[str, str] | str:
    try:
        return study_run.binary_hashes(Path(build_dir), hil)
    except study_run.RunFailed as exc:
        return str(exc)


# ---- the sweep ------------------------------------------------------------------------------------------------


def make_tasks(p: study.Plan, build_dir: Path, binaries: dict[str, str], hil: bool, out: Path) -> list[RunTask]:
    return [
        RunTask(
            index=r.index,
            key=r.key,
            params=r.params,
            scenario=r.scenario,
            build_dir=build_dir,
            binaries=binaries,
            pump_gain=r.pump_gain,
            scenario_text=r.scenario_text,
            hil=hil,
            out_dir=out / "runs" / f"{r.index:05d}-{r.key}" if hil else None,
        )
        for r in p.runs
    ]


class Progress:
    """A progress bar with the estimated time left on stderr (tqdm), or nothing."""

    def __init__(self, total: int, done: int, enabled: bool) -> None:
        self.bar: Any = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                initial=done,
                unit="run",
                file=sys.stderr,
                dynamic_ncols=True,
                smoothing=0.1,
                desc="hil sweep",
            )

    def update(self, n: int, failed: int) -> None:
        if self.bar is not None:
            self.bar.update(n)
            if failed:
                self.bar.set_postfix(failed=failed)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def sweep(
    study_path: Path,
    out: Path | None = None,
    build_dir: Path | None = None,
    hil: bool = False,
    jobs: int | None = None,
    scheduler: str | None = None,
    dask_local: int | None = None,
    batch: int | None = None,
    fresh: bool = False,
    limit: int | None = None,
    progress: bool = True,
    plots: bool = True,
) -> Path:
    """Runs the study; returns the results folder. Raises StudyError/BinaryMismatch on refusal."""
    st = study.load(study_path)
    build = (build_dir or lcmtypes.default_build_dir()).resolve()
    lcmtypes.load_types(build)
    p = study.plan(st, hil)
    out = (out or lcmtypes.REPO / "results" / f"study-{st.name}").resolve()
    out.mkdir(parents=True, exist_ok=True)
    try:
        binaries = study_run.binary_hashes(build, hil)
    except study_run.RunFailed as exc:
        raise study.StudyError(str(exc)) from exc
    rows_path = out / ROWS_NAME
    if fresh:
        rows_path.unlink(missing_ok=True)
    done = read_rows(rows_path)
    keys = {r.key for r in p.runs}
    done = {k: v for k, v in done.items() if k in keys}
    check_old_rows(done, binaries, out)
    (out / PLAN_NAME).write_text(
        json.dumps(
            {
                "study": str(st.path),
                "study_sha256": st.text_sha256,
                "base_scenario": str(st.base),
                "sampler": st.sampler,
                "seed": st.seed,
                "samples_per_combination": st.samples,
                "grid": {g.name: list(g.values) for g in st.grid},
                "runs": len(p.runs),
                "mode": "hil" if hil else "sil",
                "binaries": binaries,
            },
            indent=2,
        )
        + "\n"
    )
    todo = [t for t in make_tasks(p, build, binaries, hil, out) if t.key not in done]
    if done:
        _say(f"{len(done)} of {len(p.runs)} runs already in {rows_path}: skipped")
    if limit is not None:
        todo = todo[: max(limit, 0)]
    if hil:
        from . import compare

        # Each HIL run is a sandbox with one CPU, as hil compare runs them.
        workers = dask_local or jobs or compare.default_jobs()
    else:
        workers = dask_local or jobs or os.cpu_count() or 1
    if batch is None:
        # Enough batches to keep every worker busy to the end, few enough to keep the round trips cheap.
        batch = max(1, min(16, len(todo) // (8 * workers) if todo else 1))
    where = (
        f"Dask scheduler {scheduler}"
        if scheduler
        else f"a Dask LocalCluster of {dask_local} workers"
        if dask_local
        else f"a local pool of {min(workers, max(len(todo), 1))} processes"
    )
    _say(f"study {st.name}: {len(p.runs)} runs ({st.sampler}); {len(todo)} to do on {where}; results in {out}")
    results: Iterator[list[RunResult]]
    if scheduler or dask_local:
        results = dask_executor(todo, scheduler, dask_local, batch, build, hil)
    else:
        results = local_pool(todo, max(1, min(workers, len(todo))), batch)
    bar = Progress(len(p.runs), len(done), progress)
    failed = sum(1 for v in done.values() if v["row"].get("error"))
    t0 = time.monotonic()
    n = 0
    interrupted = False
    try:
        with rows_path.open("a") as f:
            for batch_results in results:
                for r in batch_results:
                    f.write(study_run.dumps(r) + "\n")
                    done[r.key] = {"row": r.row, "trajectory": r.trajectory}
                    failed += bool(r.row.get("error"))
                f.flush()
                n += len(batch_results)
                bar.update(len(batch_results), failed)
    except KeyboardInterrupt:
        interrupted = True  # what finished is in runs.jsonl; the table below holds it too
    finally:
        bar.close()
    wall = time.monotonic() - t0
    if n:
        _say(f"{n} runs in {wall:.1f} s ({n / wall:.1f} runs/s)")
    finish(p, done, out, plots and not interrupted)
    if len(done) < len(p.runs):
        _say(f"{len(p.runs) - len(done)} runs still to do: rerun to resume")
    if interrupted:
        raise KeyboardInterrupt
    return out


def finish(p: study.Plan, done: dict[str, dict[str, Any]], out: Path, plots: bool = True) -> None:
    """table.parquet/csv and trajectories.parquet in the plan's order, then the summary and plots."""
    from . import study_report

    rows = [done[r.key]["row"] for r in p.runs if r.key in done]
    if not rows:
        return
    write_table(rows, out)
    write_trajectories([(r.index, done[r.key]["trajectory"]) for r in p.runs if r.key in done], out)
    study_report.write(p.study, rows, [done[r.key]["trajectory"] for r in p.runs if r.key in done], out, plots)


def main(args: argparse.Namespace) -> int:
    if args.scheduler and args.dask_local:
        _say("give --scheduler or --dask-local, not both")
        return 2
    for name in ("jobs", "dask_local", "batch"):
        v = getattr(args, name)
        if v is not None and not 1 <= v <= 1024:
            _say(f"--{name.replace('_', '-')} must be 1 to 1024 (got {v})")
            return 2
    try:
        if args.plan:
            st = study.load(args.study)
            p = study.plan(st, args.hil)
            for r in p.runs:
                print(r.index, r.key, json.dumps(r.params))
            return 0
        out = sweep(
            args.study,
            out=args.out,
            build_dir=args.build_dir,
            hil=args.hil,
            jobs=args.jobs,
            scheduler=args.scheduler,
            dask_local=args.dask_local,
            batch=args.batch,
            fresh=args.fresh,
            limit=args.limit,
            progress=not args.no_progress,
            plots=not args.no_plots,
        )
    except (study.StudyError, BinaryMismatch) as exc:
        _say(str(exc))
        return 2
    _say(f"table {out / TABLE_PARQUET}, {out / TABLE_CSV}; summary {out / 'summary.md'}")
    return 0
