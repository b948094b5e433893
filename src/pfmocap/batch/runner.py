"""A batch's takes run on Dask (``dask.distributed``: a LocalCluster of ``workers``
processes of ``threads`` numba threads each by default, or the scheduler at an address:
SLURM/PBS through dask-jobqueue, Kubernetes…) or, with ``workers=0``, one after another in
this process; a failed take is reported and the others go on. Progress is a bar over the
takes (and Dask's dashboard link when it has one); ``OUT/batch.csv`` (rewritten as each
take ends) and ``OUT/batch.html`` sum them up."""

from __future__ import annotations

import csv
import html
import io
import os
from dataclasses import dataclass, field
from pathlib import Path

from pfmocap.batch.takes import CONFIG_NAME, find_takes, read_batch_config
from pfmocap.batch.work import COLUMNS, failed_row, process_take
from pfmocap.errors import InputError
from pfmocap.files import atomic_output

#: The LocalCluster's workers: no statistical profiler (it samples every thread's stack
#: every 10 ms, taking the GIL from the tracker's Python between its kernels).
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}
#: Dask's defaults for the workers' environment that pfmocap leaves out: a fixed
#: MALLOC_TRIM_THRESHOLD_ turns off glibc's adaptive mmap threshold, so every large array
#: freed is unmapped and the next one faulted in again.
KEEP_OUT_OF_WORKERS = ("MALLOC_TRIM_THRESHOLD_",)


@dataclass
class BatchRun:
    """What :func:`run_batch` did: the output folder, one row per take, the seconds."""

    out: Path
    rows: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    dashboard: str | None = None

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.rows if r["status"] == "failed"]


def run_batch(root: str | os.PathLike, out: str | os.PathLike, config: str | None = None,
              scheduler: str | None = None, workers: int | None = None, threads: int = 1,
              oversubscribe: bool = False, progress: bool = True) -> BatchRun:
    """Every take under ``root`` into ``out`` (see the module's docstring)."""
    import time

    root, out = Path(root), Path(out)
    config_path = Path(config) if config else root / CONFIG_NAME
    if config and not config_path.is_file():
        raise InputError(f"{config_path}: no such batch.toml")
    options = read_batch_config(config_path) if config_path.is_file() else {}
    takes = find_takes(root, options, exclude=out)
    if not takes:
        raise InputError(f"{root}: no session folder or recording (videos or image folders "
                         "with a calibration) found under it")
    if threads < 1:
        raise InputError(f"--threads-per-worker must be 1 or more, got {threads}")
    cores = os.cpu_count() or 1
    if workers is None:
        workers = max(1, cores // threads)
    if scheduler is None and workers * threads > cores and not oversubscribe:
        raise InputError(f"{workers} workers × {threads} threads is more than the {cores} "
                         "cores (pass --oversubscribe to run so anyway)")
    out.mkdir(parents=True, exist_ok=True)
    run = BatchRun(out)
    started = time.perf_counter()
    outputs = {t.name: out / t.name for t in takes}
    rows: dict[str, dict] = {}

    def finished(row: dict) -> None:
        rows[row["take"]] = row
        run.rows = [rows[t.name] for t in takes if t.name in rows]
        write_table(out, run.rows)

    if workers == 0 and scheduler is None:
        _serial(takes, outputs, threads, finished, progress)
    else:
        run.dashboard = _on_dask(takes, outputs, threads, workers, scheduler, finished,
                                 progress)
    run.seconds = time.perf_counter() - started
    write_page(out, run.rows)
    return run


def _serial(takes, outputs, threads, finished, progress) -> None:
    from tqdm import tqdm

    for take in tqdm(takes, desc="batch", unit="take", disable=not progress):
        finished(_guarded(take, outputs[take.name], threads))


def _guarded(take, out: Path, threads: int) -> dict:
    """:func:`process_take`, a failure turned into its row."""
    try:
        return process_take(take, out, threads)
    except Exception as error:  # noqa: BLE001 — one take's failure must not stop the batch
        return failed_row(take.name, error)


def local_cluster(workers: int, threads: int, dashboard: bool = False):
    """A LocalCluster of ``workers`` processes, one task each, with ``threads`` numba
    threads: NUMBA_NUM_THREADS is in each worker's environment *before* it starts (Dask's
    ``env`` is applied after the worker has imported its main module, and a numba imported
    then launches one thread a core: numba refuses to compile after that); without Dask's
    MALLOC_TRIM_THRESHOLD_ (:data:`KEEP_OUT_OF_WORKERS`) and its statistical profiler
    (:data:`WORKER_CONFIG`)."""
    import dask
    from distributed import LocalCluster

    environ = "distributed.nanny.pre-spawn-environ"
    spawned = {name: value for name, value in dask.config.get(environ).items()
               if name not in KEEP_OUT_OF_WORKERS}
    spawned.update(NUMBA_NUM_THREADS=str(threads), OMP_NUM_THREADS="1")
    with dask.config.set({**WORKER_CONFIG, environ: spawned}):
        before = dict(os.environ)
        try:
            return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                dashboard_address=":0" if dashboard else None)
        finally:  # the nannies set the workers' environment in this process too: undone
            for name in set(os.environ) - set(before):
                del os.environ[name]
            os.environ.update(before)


def _on_dask(takes, outputs, threads, workers, scheduler, finished, progress) -> str | None:
    from distributed import Client, as_completed
    from tqdm import tqdm

    if scheduler is None:
        cluster = local_cluster(workers, threads, dashboard=_has_bokeh())
        client = Client(cluster)
    else:
        cluster, client = None, Client(scheduler)
    try:
        link = client.dashboard_link if _has_bokeh() else None
        if progress and link:
            print(f"Dask dashboard: {link}")
        futures = {client.submit(_guarded, take, outputs[take.name], threads, pure=False,
                                 key=f"take-{k}-{take.name}"): take
                   for k, take in enumerate(takes)}
        for future in tqdm(as_completed(futures), total=len(futures), desc="batch",
                           unit="take", disable=not progress):
            take = futures[future]
            try:
                finished(future.result())
            except Exception as error:  # noqa: BLE001 — a worker lost, say
                finished(failed_row(take.name, error))
        return link
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _has_bokeh() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def write_table(out: Path, rows: list[dict]) -> Path:
    """OUT/batch.csv: a row per take, COLUMNS, atomically."""
    text = io.StringIO()
    writer = csv.DictWriter(text, COLUMNS, extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row.get(k) is None else row.get(k, "")) for k in COLUMNS})
    with atomic_output(out / "batch.csv") as temporary:
        temporary.write_text(text.getvalue())
    return out / "batch.csv"


def write_page(out: Path, rows: list[dict]) -> Path:
    """OUT/batch.html: the takes' table, each linking its report.html."""
    head = "".join(f"<th>{html.escape(c)}</th>" for c in COLUMNS if c != "report")
    body = []
    for row in rows:
        cells = []
        for column in COLUMNS:
            if column == "report":
                continue
            value = row.get(column)
            text = "" if value is None else (f"{value:.3g}" if isinstance(value, float)
                                             else str(value))
            if column == "take" and row.get("report"):
                link = html.escape(f"{row['take']}/{row['report']}", quote=True)
                cells.append(f'<td><a href="{link}">{html.escape(text)}</a></td>')
            else:
                cells.append(f"<td>{html.escape(text)}</td>")
        body.append(f'<tr class="{html.escape(row["status"])}">{"".join(cells)}</tr>')
    failed = sum(r["status"] == "failed" for r in rows)
    page = (f"<!doctype html><meta charset='utf-8'><title>pfmocap batch</title>"
            f"<style>body{{font-family:sans-serif}}td,th{{padding:2px 8px}}"
            f"tr.failed{{background:#fdd}}</style><h1>pfmocap batch: {len(rows)} takes, "
            f"{failed} failed</h1><table><tr>{head}</tr>{''.join(body)}</table>")
    with atomic_output(out / "batch.html") as temporary:
        temporary.write_text(page)
    return out / "batch.html"
