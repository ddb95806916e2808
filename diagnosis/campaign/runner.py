"""Running a campaign: in this process, on a process pool or on a Dask cluster; resume; progress.

Every run is a pure function of the campaign and its index
(:func:`~diagnosis.campaign.execute.execute_run`; seeds per run, see
:mod:`~diagnosis.campaign.draws`), so the scheduler only decides *where*
runs are computed, never *what* they give: ``workers=1``, a process pool
and a Dask cluster store the same figures run by run. The parent process
prepares the campaign once (nominal runs, learnt thresholds), ships the
:class:`~diagnosis.campaign.execute.Prepared` data to the workers, and
appends each finished run to the store in one transaction, in whatever
order runs finish.

Dask (``pip install hybond[dask]``) is imported only when ``dask=`` is
given: ``"local"`` starts a ``LocalCluster`` of ``workers`` processes with
one thread each, any other value is the address of a running scheduler
(``tcp://host:8786``), whose workers must have hybond installed.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, cast

from .spec import Campaign

if TYPE_CHECKING:
    from .execute import Prepared
from .store import STORE_FORMAT, STORE_NAME, Store, StoreError

__all__ = ["run_campaign", "Progress"]


class Progress:
    """Runs done, rate and ETA on a stream (stderr): one updating line on a terminal,
    else a line every 10 % (or 60 s)."""

    def __init__(self, total: int, done: int = 0, name: str = "campaign", stream=None,
                 enabled: bool = True):
        self.total, self.done0, self.done = total, done, done
        self.name, self.stream, self.enabled = name, stream or sys.stderr, enabled
        self.t0 = time.monotonic()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_pct, self._last_t = -1, self.t0

    def note(self, text: str) -> None:
        if self.enabled:
            print(f"{self.name}: {text}", file=self.stream, flush=True)

    def step(self, n: int = 1) -> None:
        self.done += n
        if not self.enabled:
            return
        now = time.monotonic()
        new = self.done - self.done0
        rate = new / max(now - self.t0, 1e-9)
        left = self.total - self.done
        eta = left / rate if rate > 0 else math.inf
        pct = int(100 * self.done / max(self.total, 1))
        line = (f"{self.name}: {self.done}/{self.total} runs ({pct} %), {rate:.2f} runs/s, "
                f"elapsed {_hms(now - self.t0)}, ETA {_hms(eta)}")
        if self.tty:
            print("\r" + line + " " * 4, end="" if left else "\n", file=self.stream, flush=True)
        elif pct // 10 > self._last_pct // 10 or now - self._last_t > 60 or not left:
            print(line, file=self.stream, flush=True)
            self._last_pct, self._last_t = pct, now


def _hms(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


# -- workers -------------------------------------------------------------------
_PREPARED = None


def _init_worker(prepared) -> None:
    global _PREPARED
    _PREPARED = prepared


def _pool_task(run: int) -> dict:
    from .execute import execute_run

    return execute_run(cast("Prepared", _PREPARED), run)  # set by the pool initialiser


def _dask_task(prepared, run: int) -> dict:
    from .execute import execute_run

    return execute_run(prepared, run)


def _serial(prepared, todo, sink) -> None:
    from .execute import execute_run

    for k in todo:
        sink(execute_run(prepared, k))


def _pool(prepared, todo, sink, workers: int) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # forkserver/spawn: workers start clean (no inherited BLAS threads or locks). Each
    # worker is one process per core: a BLAS thread pool per worker only oversubscribes
    # the cores (the method's small matrix products ran 6-90x slower on a loaded box with
    # two BLAS threads), so workers get one BLAS thread unless the user set it.
    blas = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    saved = {k: os.environ.get(k) for k in blas}
    for k in blas:
        os.environ.setdefault(k, "1")
    ctx = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(prepared,))
    try:
        it = iter(todo)
        pending = set()
        for k in it:  # keep a few runs per worker in flight: bounded memory, prompt stop
            pending.add(ex.submit(_pool_task, k))
            if len(pending) >= 3 * workers:
                break
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                sink(f.result())
                nxt = next(it, None)
                if nxt is not None:
                    pending.add(ex.submit(_pool_task, nxt))
    except BaseException:
        # interrupted (Ctrl-C, SIGTERM): stop the workers now, not after their current run;
        # the runs already stored are complete (one transaction each)
        ex.shutdown(wait=False, cancel_futures=True)
        for proc in list((getattr(ex, "_processes", None) or {}).values()):
            proc.terminate()
        raise
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    ex.shutdown(wait=True)


def _dask(prepared, todo, sink, address: str, workers: int) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise StoreError("--dask needs dask.distributed: pip install 'hybond[dask]'") from None
    cluster = None
    if address == "local":
        cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(address)
    try:
        p = client.scatter(prepared, broadcast=True)
        futures = client.map(_dask_task, [p] * len(todo), list(todo), pure=False)
        for f in as_completed(futures):
            sink(f.result())
            f.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_campaign(campaign: Campaign, out: str | os.PathLike, *, workers: int = 1,
                 dask: str | None = None, resume: bool = False, runs: int | None = None,
                 progress: bool | Callable = True, report: bool = True):
    """Run ``campaign``, streaming results to ``out/results.sqlite``; returns its results.

    Parameters
    ----------
    campaign : Campaign
    out : path
        Output directory (created): the store, and the report when
        ``report`` (``report.md`` and PNG files).
    workers : int
        Processes (1: this process). With ``dask="local"``, the number of
        Dask workers.
    dask : str, optional
        ``"local"`` or a scheduler address: run on a Dask cluster.
    resume : bool
        Continue a store of the same campaign, skipping the finished runs.
        Without it an existing store is an error (nothing is overwritten).
    runs : int, optional
        Override the campaign's number of runs (a shorter try, or more).
    progress : bool
        Runs done, rate and ETA on stderr.

    Returns
    -------
    CampaignResults

    Raises
    ------
    StoreError
        ``out`` holds results of another campaign, or results without
        ``resume``.
    """
    from .execute import prepare
    from .store import open_results

    if runs is not None:
        campaign = campaign.with_runs(runs)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / STORE_NAME
    existed = path.exists()
    with Store(path) as store:
        meta = store.meta()
        digest = campaign.digest()
        if existed and meta:
            if not resume:
                raise StoreError(f"{out} already holds campaign results; pass --resume to "
                                 f"continue them, or choose another --out")
            if meta.get("digest") != digest:
                raise StoreError(f"{out} holds results of another campaign (or the campaign or "
                                 f"its model changed since); choose another --out")
        done = store.done()
        todo = [k for k in range(campaign.runs) if k not in done]
        prog = Progress(campaign.runs, len(done & set(range(campaign.runs))), campaign.name,
                        enabled=bool(progress))
        if done:
            prog.note(f"resuming: {len(done)} runs stored, {len(todo)} to run")
        prog.note("preparing (nominal runs, thresholds)")
        prepared = prepare(campaign, prog.note)
        store.set_meta(format=STORE_FORMAT, digest=digest, campaign=campaign.text,
                       source=str(campaign.source), runs=str(campaign.runs), name=campaign.name,
                       diagnosers=[d.name for d in campaign.diagnosers],
                       magnitude_bins=str(campaign.magnitude_bins),
                       pod_target=str(campaign.pod_target),
                       prepared=_prepared_json(prepared))

        def sink(result: dict) -> None:
            store.append(result)
            prog.step()

        where = "this process" if dask is None and workers <= 1 else (
            f"Dask ({dask})" if dask else f"{workers} worker processes")
        if todo:
            prog.note(f"{len(todo)} runs on {where}")
        t0 = time.monotonic()
        if not todo:
            pass
        elif dask is not None:
            _dask(prepared, todo, sink, dask, workers)
        elif workers <= 1:
            _serial(prepared, todo, sink)
        else:
            _pool(prepared, todo, sink, workers)
        store.set_meta(wall_seconds=f"{time.monotonic() - t0:.3f}", workers=str(workers),
                       dask=str(dask))
    results = open_results(out)
    if report:
        from .report import write_report

        md = write_report(results, out)
        prog.note(f"report written to {md}")
    return results


def _prepared_json(p) -> str:
    from .execute import uses_thresholds

    method = {d.name: d.method for d in p.campaign.diagnosers}
    return json.dumps({
        "thresholds": {d: [T.tolist() for T in Ts] for d, Ts in p.thresholds.items()
                       if uses_thresholds(method[d])},
        "poles": {d: None if v is None else [str(x) for x in v] for d, v in p.poles.items()},
        "modes": p.mode_names, "outputs": p.output_names,
        "output_range": p.nominal.output_range, "switches": p.nominal.switches,
        "detectable": {f"{prof},{lv}": sizes for (prof, lv), sizes in p.nominal.detectable.items()},
        "isolable": None if p.isolability is None else p.isolability.isolable_faults,
        "groups": None if p.isolability is None else sorted(
            {tuple(g) for g in p.isolability.groups.values()})})
