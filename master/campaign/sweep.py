"""``orbatt sweep``: Monte Carlo and parameter campaigns on Dask (dask.distributed).

The client (this process) reads the campaign file (:mod:`master.config.campaign`),
generates every sample up front from the seed, resolves and hashes each
sample's scenario, builds the FMUs once, and submits one task per unfinished
sample to a dask.distributed cluster: a LocalCluster of worker processes
(one thread each) or an existing scheduler (``--scheduler ADDRESS``). Each
task is a :func:`master.engine.run.run_scenario` into ``OUT/runs/<index>/`` without
figures; its metrics come back to the client, which appends one row to
``OUT/runs.csv`` as each run finishes.

Nothing lost, nothing repeated: rows are flushed as they arrive; a failing
sample is a row with its one-line error as status; a rerun into the same OUT
skips every sample whose (index, scenario hash) already has a row; Ctrl-C
cancels what is left and closes the cluster, keeping what finished.

At the end ``OUT/summary.csv`` (statistics per metric over the ok runs) and
the figures in ``OUT/plots/`` are written from runs.csv.
"""
from __future__ import annotations

import asyncio
import contextlib
import csv
import json
import logging
import math
import os
import shutil
import signal
import sys
import tempfile
import time
import socket
import uuid
from pathlib import Path
from typing import IO, Any, Callable, Iterable, Iterator, Optional, Sequence, Union

import numpy as np
from tqdm import tqdm

from ..config.campaign import KNOWN_METRICS, RUN_METRICS, SUM_METRICS, Campaign, Sample, load_campaign, with_cli_options
from ..config.locate import CONVERGED_M
from ..config.mission import Mission
from ..config.scenario import DEFAULT_FMUS, Scenario
from ..config.sections import end_time, target_period
from ..engine.supervise import run_mission_supervised
from ..errors import CampaignError, OrbattError, require_extra
from ..fmi import build as build_mod
from ..fmi.resolve import resolve_fmu
from ..output.campaign_plots import Row, finite_float, plot_campaign
from ..output.folder import OutputFolder
from ..output.results import convergence_from_csv
from .cluster import connect
from ..output.run_folder import RESULTS_CSV

#: dask configuration of the LocalCluster (scheduler, nannies and workers). A run is one
#: CPU-bound Python thread; the cluster's background work competes with it for the CPU
#: and, inside the worker, for the GIL: the statistical profiler (samples the running
#: task's stack every 10 ms), the event-loop tick (every 20 ms), the system and memory
#: monitors. Defaults cost ~8 % of a run's wall time here, these ~3 % (benchmarks/bench_sweep.py).
#: For a cluster of your own, the same as environment variables: DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL=1s ...
CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
}

BASE_COLUMNS = ("index", "status", "scenario_hash")
STATS = ("n", "missing", "mean", "sd", "min", "p5", "p50", "p95", "max")


# ---------------------------------------------------------------- worker side
def _one_line(text: object) -> str:
    """``text`` on one line (whitespace runs collapsed); "error" when empty."""
    text = " ".join(str(text).split())
    return text or "error"


def run_sample(mission: Mission, index: int, run_dir: Union[str, Path], converged_below_m: float = 10.0,
               backend: str = "fmi", time_limit_s: Optional[float] = None,
               within: Optional[Union[str, Path]] = None) -> dict[str, Any]:
    """Run one sample (on a worker): its mission into run_dir; return its metrics.

    Never raises for a failing run: the result's ``status`` is "ok" or the
    one-line error. A formation's metrics are the worst over its chasers
    (:func:`worst_over_chasers`) plus ``<chaser>.<metric>`` for each chaser.
    ``within``: the campaign folder run_dir must stay inside.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    run_dir = Path(run_dir)
    shared = mission.base     # the shared [run] and [target]
    # an earlier run_dir (an interrupted campaign): its files are replaced, nothing else is touched
    metrics: dict[str, Any] = {}
    status = "ok"
    try:
        # in a supervised child: a crash or a hung FMU is this sample's failed row, the campaign goes on
        m = run_mission_supervised(mission, run_dir, fmi_timeout_s=shared.run.fmi_call_timeout_s,
                                   time_limit_s=time_limit_s, backend=backend, progress=False, plot=False,
                                   within=within)      # OUT/runs/<index> stays inside OUT
        s = m.get("summary", {})
        if "chasers" in s:       # a formation's summary: the worst over the chasers, and each chaser's
            per = {n: _chaser_metrics(s["chasers"][n], run_dir / mission.folder(n), shared, converged_below_m)
                   for n in s["chasers"]}
            metrics = worst_over_chasers(per)
            metrics.update({f"{n}.{k}": v for n, d in per.items() for k, v in d.items()})
            metrics["total_delta_v_m_s"] = sum(d["delta_v_m_s"] for d in per.values())
        else:
            metrics = _chaser_metrics(s, run_dir, shared, converged_below_m)
            metrics["total_delta_v_m_s"] = metrics.get("delta_v_m_s")
    except OrbattError as exc:
        status = _one_line(exc)
    except Exception as exc:  # a bug or an FMU crash: still one row, the campaign goes on
        status = _one_line(f"{type(exc).__name__}: {exc}")
    metrics["wall_time_s"] = time.perf_counter() - t0
    metrics["cpu_time_s"] = time.process_time() - c0     # of the whole worker process meanwhile
    return {"index": index, "status": status, "metrics": metrics}


def _chaser_metrics(s: dict[str, Any], run_dir: Path, sc: Scenario, converged_below_m: float) -> dict[str, Any]:
    """The metrics of one chaser's summary ``s``; convergence measured again from its
    results.csv when the campaign's threshold is not the run's."""
    metrics = {k: s[k] for k in KNOWN_METRICS if k in s}
    if "final_rel_pos_m" in s and converged_below_m != s.get("converged_below_m", CONVERGED_M):
        t_conv = convergence_from_csv(run_dir / RESULTS_CSV, converged_below_m).time_s
        metrics["convergence_time_s"] = t_conv
        metrics["convergence_orbit"] = None if t_conv is None else t_conv / target_period(sc)
    return metrics


#: How the worst over chasers is taken: the least simulated time, else the largest value.
_WORST: dict[str, Callable[[list[Any]], Any]] = {"simulated_time_s": min}


def worst_over_chasers(per: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """{metric: worst value over the chasers} of {chaser: {metric: value}}.

    The largest value (the latest convergence, the largest ΔV, error, count), the least
    simulated time; a convergence is None (never) when any chaser never converged.
    """
    out: dict[str, Any] = {}
    for m in KNOWN_METRICS:
        if m in RUN_METRICS + SUM_METRICS or not any(m in d for d in per.values()):
            continue
        vals = [d.get(m) for d in per.values()]
        given = [v for v in vals if v is not None]
        if len(given) < len(vals):
            out[m] = None
        else:
            out[m] = _WORST.get(m, max)(given)
    return out


def _orbits(camp: Campaign) -> Optional[float]:
    """[target orbits] the span a campaign's samples simulate (that of its first sample), or None."""
    samples = camp.generate()
    mission = camp.resolve(samples[0])[0] if samples else None
    if mission is None:
        return None
    return end_time(mission.base) / target_period(mission.base)


def fmu_problems(specs: Iterable[str]) -> list[str]:
    """Why the project FMUs named in specs cannot be used as they are here (no building)."""
    fmu_dir = build_mod.fmu_dir()
    problems: list[str] = []
    for spec in sorted(set(specs)):
        if spec.endswith(".fmu"):
            continue
        if (build_mod.SOURCES / f"{spec}.py").is_file():
            state = build_mod.built_state(spec, fmu_dir)
            if state is not None:
                problems.append(f"{fmu_dir / f'{spec}.fmu'} {state}")
        elif not (fmu_dir / f"{spec}.fmu").is_file():
            problems.append(f"{fmu_dir / f'{spec}.fmu'} missing")
    return problems


def worker_check(specs: Iterable[str]) -> dict[str, Any]:
    """Run on every worker before submitting: can it import the project and use the FMUs?
    (Also imports what a run needs, so the first sample's wall time is not an import time.)"""
    # on purpose: import here (in the worker) what a run loads, fmpy included
    import fmpy  # noqa: F401
    from ..engine import run, system  # noqa: F401
    return {"host": socket.gethostname(), "pid": os.getpid(), "python": sys.executable,
            "problems": fmu_problems(specs)}


# ---------------------------------------------------------------- runs.csv
def _cell(v: Any) -> str:
    """A value as a runs.csv / summary.csv cell (None empty, bools lower case, lists as JSON)."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return json.dumps(list(v))
    return str(v)


class RunsFile:
    """OUT/runs.csv: read what is there, append a flushed row per finished run."""

    def __init__(self, path: Union[str, Path], columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        self.rows: list[Row] = []
        self._f: Optional[IO[str]] = None
        if self.path.is_file() and self.path.stat().st_size > 0:
            self._repair()
            try:
                with open(self.path, newline="", encoding="utf-8") as f:
                    lines = f.read().splitlines(keepends=True)
            except UnicodeDecodeError as exc:
                raise CampaignError(f"{self.path}: not UTF-8 text (byte {exc.start}), not a runs.csv orbatt "
                                    f"wrote: use another --out or move it away") from None
            reader = csv.reader(lines)
            header = next(reader, None)
            if header is not None and header != self.columns:
                raise CampaignError(
                    f"{self.path} was written by a different campaign (columns {', '.join(header)}; "
                    f"this one has {', '.join(self.columns)}): use another --out or remove it")
            for r in reader:
                if len(r) != len(self.columns):
                    continue
                row: Row = dict(zip(self.columns, r))
                try:
                    row["index"] = int(row["index"])
                except ValueError:
                    continue
                self.rows.append(row)

    def _repair(self) -> None:
        """Drop a partial last line (a hard kill in the middle of a write)."""
        with open(self.path, "rb+") as f:
            data = f.read()
            if data and not data.endswith(b"\n"):
                f.truncate(data.rfind(b"\n") + 1)

    def open(self) -> RunsFile:
        """Open for appending (locked against a second sweep; the header written to a new file)."""
        new = not self.path.is_file() or self.path.stat().st_size == 0
        self._f = open(self.path, "a", newline="")
        with contextlib.suppress(ImportError, OSError):
            import fcntl
            try:
                fcntl.flock(self._f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                self._f.close()
                raise CampaignError(f"{self.path}: another orbatt sweep is writing to this folder") from None
        self._w = csv.writer(self._f)
        if new:
            self._w.writerow(self.columns)
            self._f.flush()
        return self

    def append(self, row: Row) -> None:
        """Write one row and flush it to the disk."""
        assert self._f is not None, "RunsFile.append before open"
        cells = [_cell(row.get(c)) for c in self.columns]
        self._w.writerow(cells)
        self._f.flush()
        os.fsync(self._f.fileno())
        self.rows.append(dict(zip(self.columns, cells), index=row["index"]))

    def close(self) -> None:
        """Close the file (safe to call more than once)."""
        if self._f is not None and not self._f.closed:
            self._f.close()


def current_rows(rows: Iterable[Row], hashes: dict[int, str]) -> dict[int, Row]:
    """Per sample index, the last row whose scenario hash is this campaign's (index → row)."""
    out: dict[int, Row] = {}
    for r in rows:
        if hashes.get(r["index"]) == r["scenario_hash"]:
            out[r["index"]] = r
    return out


# ---------------------------------------------------------------- summary and plots
def summarize(rows: Sequence[Row], metrics: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Statistics of each metric over the ok rows: {metric: {n, missing, mean, sd, min, p5, ...}}.

    ``missing`` counts ok runs without a value (e.g. convergence_orbit of a run
    that never converged).
    """
    ok = [r for r in rows if r["status"] == "ok"]
    out: dict[str, dict[str, Any]] = {}
    for m in metrics:
        vals = [v for v in (finite_float(r.get(m)) for r in ok) if v is not None]
        st: dict[str, Any] = {"n": len(vals), "missing": len(ok) - len(vals)}
        if vals:
            a = np.asarray(vals)
            st.update(mean=float(a.mean()), sd=float(a.std(ddof=1)) if len(a) > 1 else None,
                      min=float(a.min()), max=float(a.max()),
                      **{f"p{q}": float(np.percentile(a, q)) for q in (5, 50, 95)})
        out[m] = st
    return out


def write_summary(path: Union[str, Path], stats: dict[str, dict[str, Any]],
                  folder: Optional[OutputFolder] = None) -> Path:
    """summary.csv: through ``folder`` (an OutputFolder: a fresh temporary file renamed atomically)."""
    cm = folder.atomic(Path(path).name, "w", newline="") if folder is not None else open(path, "w", newline="")
    with cm as f:
        w = csv.writer(f)
        w.writerow(("metric",) + STATS)
        for m, st in stats.items():
            w.writerow([m] + [_cell(st.get(k)) for k in STATS])
    return Path(path)


# ---------------------------------------------------------------- the client
@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Processes started inside inherit an ignored SIGINT: Ctrl-C reaches only the client,
    which then closes the cluster in order (no tracebacks from every worker)."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:        # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _prebuild(campaign: Campaign, missions: Iterable[Mission]) -> set[str]:
    """Build (or check up to date) every project FMU the samples use, once, in the client.
    Returns the model specs used. Failures are left to the runs (they become failed rows)."""
    specs: set[str] = set()
    done: set[tuple[str, Optional[Path]]] = set()
    if campaign.backend != "fmi":
        return specs
    for sc in (sc for m in missions for _, sc in m.spacecraft):
        base = Path(sc.source).parent if sc.source else None
        for inst in sc.instances:
            spec = sc.fmus.get(inst, DEFAULT_FMUS[inst])
            if (spec, base) in done:
                continue
            done.add((spec, base))
            if not spec.endswith(".fmu"):
                specs.add(spec)
            with contextlib.suppress(OrbattError):
                resolve_fmu(spec, base, build=True)
    return specs


def _open_cluster(workers: Optional[int], scheduler: Optional[str]) -> tuple[Any, Any]:
    """(Client, LocalCluster or None): connected to ``scheduler``, or a new local cluster of ``workers``."""
    import dask                            # dask (heavy) is loaded when a campaign runs only
    from dask.distributed import Client, LocalCluster
    if scheduler:            # TLS from the Dask configuration; warns of plain tcp:// off this machine
        return connect(scheduler, timeout="20s"), None
    n = workers or os.cpu_count() or 1
    scratch = tempfile.mkdtemp(prefix="orbatt-dask-")   # the workers' scratch space, removed on close
    with _sigint_ignored(), dask.config.set({**CLUSTER_CONFIG, "temporary-directory": scratch}):
        # silence_logs: the workers' shutdown chatter (heartbeats to a closing scheduler);
        # run errors come back as failed rows, not as log lines
        # no dashboard; the scheduler's HTTP server (health checks) on a free port: a fixed
        # port (8787) taken by another cluster would make dask warn "Port 8787 is already in use"
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.CRITICAL,
                                   scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"})
        except BaseException:
            shutil.rmtree(scratch, ignore_errors=True)
            raise
    cluster.orbatt_scratch = scratch     # type: ignore[attr-defined]  # removed with the cluster (_close_cluster)
    try:
        return Client(cluster), cluster
    except BaseException:
        cluster.close()
        shutil.rmtree(scratch, ignore_errors=True)
        raise


def _check_workers(client: Any, specs: Iterable[str]) -> dict[str, dict[str, Any]]:
    """:func:`worker_check` on every worker; CampaignError naming the first worker that cannot run."""
    try:
        infos = client.run(worker_check, sorted(specs))
    except Exception as exc:
        raise CampaignError(f"the Dask workers cannot run orbatt: {_one_line(f'{type(exc).__name__}: {exc}')} "
                            f"(install orbatt in the workers' environment: pip install 'orbatt[sweep]', or pip install -e '.[sweep]' "
                            f"from a checkout)") from None
    if not infos:
        raise CampaignError("the Dask cluster has no workers")
    bad = {w: i["problems"] for w, i in infos.items() if i["problems"]}
    if bad:
        w, probs = next(iter(bad.items()))
        raise CampaignError(f"worker {w} ({infos[w]['host']}): {'; '.join(probs)} "
                            f"(run `orbatt build` in the workers' environment)")
    return infos


def _write_campaign_json(folder: OutputFolder, camp: Campaign, samples: Sequence[Sample],
                         hashes: dict[int, str]) -> None:
    """OUT/campaign.json (the folder's manifest): the checked campaign and every sample (values, overrides, hash)."""
    folder.files.update(("runs.csv", "summary.csv"))
    folder.write_manifest({
        "campaign": camp.to_dict(), "n_samples": len(samples),
        "samples": [{"index": s.index, "values": s.values, "overrides": list(s.overrides),
                     "scenario_hash": hashes[s.index]} for s in samples]})


def _samples_to_run(samples: Sequence[Sample], runs: RunsFile, hashes: dict[int, str],
                    retry_failed: bool) -> tuple[dict[int, Row], list[Sample]]:
    """(rows already there that count: index → row, samples to run now)."""
    have = current_rows(runs.rows, hashes)
    if retry_failed:
        have = {i: r for i, r in have.items() if r["status"] == "ok"}
    return have, [s for s in samples if s.index not in have]


class _Rows:
    """Turns finished samples into runs.csv rows, counts them and moves the progress bar."""

    def __init__(self, camp: Campaign, runs: RunsFile, hashes: dict[int, str], result: dict[str, Any],
                 n_failed: int) -> None:
        self.camp, self.runs, self.hashes, self.result = camp, runs, hashes, result
        self.n_failed = n_failed
        self.bar: Any = None

    def start_bar(self, total: int, initial: int) -> None:
        """A tqdm bar over the samples, ``initial`` of ``total`` already done."""
        self.bar = tqdm(total=total, initial=initial, unit="run", desc=self.camp.name, dynamic_ncols=True)
        self.bar.set_postfix_str(f"failed {self.n_failed}")

    def finished(self, sample: Sample, status: str, metrics: dict[str, Any]) -> None:
        """Record one finished sample: its row, the counts, the bar."""
        self.runs.append({"index": sample.index, "status": status, "scenario_hash": self.hashes[sample.index],
                          **{k: sample.values.get(k) for k in self.camp.parameters},
                          **{m: metrics.get(m) for m in self.camp.columns}})
        self.result["ran"] += 1
        if status != "ok":
            self.n_failed += 1
        if self.bar is not None:
            self.bar.set_postfix_str(f"failed {self.n_failed}", refresh=False)
            self.bar.update(1)

    def close_bar(self) -> None:
        """Close the progress bar if there is one."""
        if self.bar is not None:
            self.bar.close()


def _submit_and_collect(client: Any, camp: Campaign, submit: Sequence[tuple[Sample, Mission]],
                        out: Path,
                        rows: _Rows, futures: list[Any], sample_time_limit_s: Optional[float] = None) -> None:
    """Submit one task per (sample, scenario) and record each result as it completes."""
    from dask.distributed import as_completed     # dask (heavy): loaded when a campaign runs only
    by_key: dict[str, Sample] = {}
    for s, sc in submit:
        root = out.resolve()         # the campaign folder; OUT/runs/<index> is not resolved (no symlink)
        fut = client.submit(run_sample, sc, s.index, str(root / "runs" / str(s.index)),
                            camp.converged_below_m, camp.backend, sample_time_limit_s, str(root), pure=False,
                            key=f"orbatt-sample-{s.index}-{uuid.uuid4().hex[:12]}")
        futures.append(fut)
        by_key[fut.key] = s
    for fut in as_completed(futures):
        try:
            res = fut.result()
            status, metrics = res["status"], res["metrics"]
        except (Exception, asyncio.CancelledError) as exc:   # worker died (KilledWorker), cancelled, ...
            status, metrics = _one_line(f"{type(exc).__name__}: {exc}"), {}
        rows.finished(by_key[fut.key], status, metrics)
        fut.release()


def _close_cluster(client: Any, cluster: Any, futures: Sequence[Any], own_client: bool) -> None:
    """Cancel what has not finished; close the client and the local cluster if they are ours."""
    if futures and client is not None:
        with contextlib.suppress(Exception):
            client.cancel([f for f in futures if not f.done()])
    if own_client and client is not None:
        with _sigint_ignored(), contextlib.suppress(Exception):
            client.close()
        if cluster is not None:
            with _sigint_ignored(), contextlib.suppress(Exception):
                cluster.close()
            scratch = getattr(cluster, "orbatt_scratch", None)
            if scratch:
                shutil.rmtree(scratch, ignore_errors=True)


def _where(scheduler: Optional[str], cluster: Any) -> str:
    """Which cluster the samples run on, for the message."""
    if cluster is None and scheduler:
        return f"of scheduler {scheduler}"
    return "of a local cluster" if cluster is not None else "of the given client"


def _summarize_into(result: dict[str, Any], out: Path, runs: RunsFile, hashes: dict[int, str],
                    metrics: Sequence[str], folder: Optional[OutputFolder] = None) -> list[Row]:
    """Count and summarise every row of this campaign (also after Ctrl-C); write summary.csv."""
    rows = list(current_rows(runs.rows, hashes).values())
    result["failed"] = sum(1 for r in rows if r["status"] != "ok")
    result["finished"] = len(rows)
    stats = summarize(rows, metrics)
    result["summary"] = stats
    result["runs_csv"] = str(runs.path)
    result["summary_csv"] = str(write_summary(out / "summary.csv", stats, folder))
    return rows


def run_sweep(campaign: Union[str, Path, Campaign], out_dir: Union[str, Path], workers: Optional[int] = None,
              scheduler: Optional[str] = None, client: Any = None, progress: bool = True, plot: bool = True,
              retry_failed: bool = False, report: Optional[Callable[[str], None]] = None,
              samples: Optional[int] = None, overrides: Sequence[str] = (),
              sample_time_limit_s: Optional[float] = None) -> dict[str, Any]:
    """Run a campaign (a file path or a loaded :class:`Campaign`) into out_dir.

    ``client``: an existing dask.distributed Client to use (neither created nor
    closed here); else ``scheduler`` (address) or a LocalCluster of ``workers``
    processes (default os.cpu_count()). ``samples`` and ``overrides`` change the
    campaign as ``--samples`` and ``--set`` do (:func:`with_cli_options`).
    Returns a dict: total, skipped (rows already there), ran (samples attempted
    now, failed ones included), failed (failed rows of the campaign, old and
    new), finished, interrupted, summary (see :func:`summarize`), wall_time_s,
    and the paths written. KeyboardInterrupt is re-raised after the cluster is closed.
    """
    t_start = time.perf_counter()
    if client is None:
        require_extra("sweep", "a campaign (orbatt sweep)")
    camp = campaign if isinstance(campaign, Campaign) else load_campaign(campaign)
    camp = with_cli_options(camp, samples, overrides)
    early = None
    if scheduler and client is None:   # a bad or unreachable scheduler is refused before out_dir is touched
        client = early = connect(scheduler, timeout="20s")
    try:
        with OutputFolder(out_dir, manifest="campaign.json", report=report) as folder:
            folder.claim(["runs.csv", "summary.csv", "campaign.json"])
            return _run_sweep(camp, folder, t_start, workers, scheduler, client, progress, plot, retry_failed,
                              report, sample_time_limit_s)
    finally:
        if early is not None:
            _close_cluster(early, None, (), True)


def _run_sweep(camp: Campaign, folder: OutputFolder, t_start: float, workers: Optional[int],
               scheduler: Optional[str], client: Any, progress: bool, plot: bool, retry_failed: bool,
               report: Optional[Callable[[str], None]], sample_time_limit_s: Optional[float]) -> dict[str, Any]:
    """run_sweep's steps in a claimed output folder."""
    say = report or (lambda msg: None)
    out = folder.path
    all_samples = camp.generate()
    resolved = {s.index: camp.resolve(s) for s in all_samples}
    hashes = {i: h for i, (_, h, _) in resolved.items()}
    runs = RunsFile(out / "runs.csv", list(BASE_COLUMNS) + list(camp.parameters) + list(camp.columns))
    _write_campaign_json(folder, camp, all_samples, hashes)     # lists runs.csv before it is created
    runs.open()
    have, todo = _samples_to_run(all_samples, runs, hashes, retry_failed)
    result = {"total": len(all_samples), "skipped": len(all_samples) - len(todo), "ran": 0, "failed": 0,
              "interrupted": False, "out": str(out)}
    say(f"campaign {camp.name}: {len(all_samples)} samples of {Path(camp.scenario_path).stem} -> {out}/")
    if result["skipped"]:
        say(f"{result['skipped']} of {len(all_samples)} samples already finished in {out}/runs.csv: skipped")
    rows = _Rows(camp, runs, hashes, result, sum(1 for r in have.values() if r["status"] != "ok"))
    own_client, cluster = client is None and bool(todo), None
    futures: list[Any] = []
    try:
        submit: list[tuple[Sample, Mission]] = []
        for s in todo:       # samples whose scenario is refused are failed rows at once (no worker needed)
            sc, _, err = resolved[s.index]
            if sc is None:      # refused: resolve gives (None, hash, error)
                rows.finished(s, _one_line(err), {})
            else:
                submit.append((s, sc))
        if submit:
            specs = _prebuild(camp, [sc for _, sc in submit])
            if own_client:        # never more local workers than samples to run
                client, cluster = _open_cluster(min(workers or os.cpu_count() or 1, len(submit)), scheduler)
            infos = _check_workers(client, specs)
            say(f"running {len(submit)} samples on {len(infos)} worker(s) {_where(scheduler, cluster)}")
        if progress:         # after the messages: a bar and a printed line never share the terminal line
            rows.start_bar(len(all_samples), len(all_samples) - len(submit))
        if submit:
            _submit_and_collect(client, camp, submit, out, rows, futures, sample_time_limit_s)
    except KeyboardInterrupt:
        result["interrupted"] = True
        raise
    finally:
        rows.close_bar()
        runs.close()
        _close_cluster(client, cluster, futures, own_client)
        done_rows = _summarize_into(result, out, runs, hashes, camp.columns, folder)
        result["wall_time_s"] = time.perf_counter() - t_start
    if plot:
        result["figures"] = [str(p) for p in plot_campaign(out, done_rows, camp.parameters, camp.columns,
                                                                   grid=[k for k, _ in camp.grid],
                                                                   converged_below_m=camp.converged_below_m,
                                                                   orbits=_orbits(camp))]
    return result
