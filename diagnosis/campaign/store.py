"""The result store of a campaign: one SQLite file, one row per run (and per diagnoser).

Why SQLite (the standard library's :mod:`sqlite3`) and not Parquet: a
campaign *appends* one run at a time, from a long job that may be killed at
any moment. SQLite commits each run's rows (its draws, every diagnoser's
metrics, the ROC indications) in one transaction: after a kill the file
holds every finished run and no half-written one, so ``--resume`` reads
which runs are done and runs the others. Parquet files are written whole
(appending means new files, and a file being written when the process dies
is lost or corrupt) and need pyarrow, a new dependency; the stored tables
are small (a few hundred bytes per run), and a DataFrame is one
``read_sql`` away (:func:`open_results`). A commit per run costs ~0.3 ms
(WAL, ``synchronous=NORMAL``: no fsync per commit), 0.1 % of a 10 s run of
the paper's system; batching several runs per transaction would save that
and lose the guarantee that a kill loses no finished run, so it is not done.

Tables
------
``meta(key, value)``
    ``format``, ``digest`` (campaign text and model file, SHA-256),
    ``campaign`` (its text), ``source`` (path), ``runs``, ``prepared`` (the
    learnt thresholds and nominal scales, JSON).
``runs``
    One row per run: the draws (:meth:`~diagnosis.campaign.draws.RunDraw.row`),
    ``samples``, ``true_switches``, ``sim_seconds``.
``results``
    One row per run and diagnoser: the metrics of
    :func:`~diagnosis.campaign.metrics.score_run` (lists as JSON),
    ``seconds``.
``indications``
    ``(run, diagnoser, scale, indication)``: the first indication with the
    thresholds times ``scale`` (the ROC).
"""
from __future__ import annotations

import json
import math
import sqlite3
from pathlib import Path

__all__ = ["Store", "StoreError", "open_results", "CampaignResults", "STORE_NAME", "TIMING_COLUMNS"]

STORE_NAME = "results.sqlite"
STORE_FORMAT = "hybond-campaign-store/1"
#: Columns that hold wall-clock times (differ between runs of the same campaign).
TIMING_COLUMNS = ("sim_seconds", "sim_cpu_seconds", "seconds", "cpu_seconds", "roc_cpu_seconds",
                  "run_cpu_seconds")

from bondgraph.errors import HybondError  # noqa: E402


class StoreError(HybondError):
    """The output directory holds another campaign, or a store that cannot be read."""


def _sql_value(v):
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float) and math.isnan(v):
        return None
    if hasattr(v, "item"):  # numpy scalars
        return _sql_value(v.item())
    return v


class Store:
    """An open store (see the module docstring); use as a context manager."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.db = sqlite3.connect(self.path)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
        self.db.commit()
        self._columns: dict[str, list[str]] = {}

    def close(self) -> None:
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- meta --------------------------------------------------------------
    def meta(self) -> dict:
        return dict(self.db.execute("SELECT key, value FROM meta").fetchall())

    def set_meta(self, **items) -> None:
        with self.db:
            self.db.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)",
                                [(k, v if isinstance(v, str) else json.dumps(v)) for k, v in items.items()])

    # -- rows ----------------------------------------------------------------
    def _table(self, name: str, row: dict, key: str) -> list[str]:
        cols = self._columns.get(name)
        if cols is None:
            have = [r[1] for r in self.db.execute(f"PRAGMA table_info({name})")]
            if not have:
                defs = ", ".join(f'"{c}"' for c in row)
                self.db.execute(f"CREATE TABLE {name} ({defs}, PRIMARY KEY ({key}))")
                have = list(row)
            cols = self._columns[name] = have
        for c in row:
            if c not in cols:  # a newer hybond added a metric: widen the table
                self.db.execute(f'ALTER TABLE {name} ADD COLUMN "{c}"')
                cols.append(c)
        return cols

    def _insert(self, name: str, rows: list[dict], key: str) -> None:
        if not rows:
            return
        cols = self._table(name, rows[0], key)
        q = f'INSERT OR REPLACE INTO {name} ({", ".join(f"{chr(34)}{c}{chr(34)}" for c in cols)}) ' \
            f'VALUES ({", ".join("?" for _ in cols)})'
        self.db.executemany(q, [[_sql_value(r.get(c)) for c in cols] for r in rows])

    def append(self, out: dict) -> None:
        """Write one run's rows (:func:`~diagnosis.campaign.execute.execute_run`) in one transaction."""
        run = out["run"]["run"]
        with self.db:
            self._insert("runs", [out["run"]], "run")
            self._insert("results", [{"run": run} | r for r in out["results"]], "run, diagnoser")
            self._insert("indications", [{"run": run, "diagnoser": d, "scale": s, "indication": i}
                                         for d, s, i in out["indications"]], "run, diagnoser, scale")

    def done(self) -> set[int]:
        """Indices of the runs already stored."""
        try:
            return {r[0] for r in self.db.execute("SELECT run FROM runs")}
        except sqlite3.OperationalError:
            return set()


def open_results(out: str | Path) -> "CampaignResults":
    """The results of the campaign stored in directory ``out`` (or at that SQLite path)."""
    path = Path(out)
    if path.is_dir():
        path = path / STORE_NAME
    if not path.is_file():
        raise StoreError(f"no campaign results at {path}")
    return CampaignResults(path)


class CampaignResults:
    """A store read back as pandas DataFrames.

    Attributes
    ----------
    runs : DataFrame
        One row per run (the draws), ordered by run.
    results : DataFrame
        One row per run and diagnoser: the metrics joined with the run's
        draws (``fault_class``, ``label``, ``magnitude``, ``noise``,
        ``mismatch``...), ordered by run then diagnoser order of the file.
    indications : DataFrame
        ``run, diagnoser, scale, indication`` (ROC).
    meta : dict
    """

    def __init__(self, path: Path):
        import pandas as pd

        self.path = Path(path)
        db = sqlite3.connect(self.path)
        try:
            self.meta = dict(db.execute("SELECT key, value FROM meta").fetchall())
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            read = (lambda t, order: pd.read_sql(f"SELECT * FROM {t} ORDER BY {order}", db)
                    if t in tables else pd.DataFrame())
            self.runs = read("runs", "run")
            res = read("results", "run")
            self.indications = read("indications", "run, diagnoser, scale")
        finally:
            db.close()
        order = json.loads(self.meta.get("diagnosers", "[]"))
        bool_cols = ["faulty", "false_positive", "alarm_before_onset", "detected", "missed",
                     "isolated_first", "isolated_exact", "isolable", "isolated_group"]
        if len(res):
            for c in bool_cols:
                if c in res:
                    res[c] = res[c].astype(bool)
            res["reid_times"] = res["reid_times"].map(json.loads)
            res["named"] = res["named"].map(json.loads)
            draws = self.runs.drop(columns=[c for c in ("sim_seconds", "sim_cpu_seconds",
                                                        "run_cpu_seconds", "true_switches")
                                            if c in self.runs])
            res = res.merge(draws, on="run", how="left", suffixes=("", "_run"))
            if order:
                res["_o"] = res["diagnoser"].map({d: k for k, d in enumerate(order)})
                res = res.sort_values(["run", "_o"]).drop(columns="_o")
            res = res.reset_index(drop=True)
            res["fault_class"] = res["fault_class"].fillna("none")
        self.results = res

    @property
    def diagnosers(self) -> list[str]:
        order = json.loads(self.meta.get("diagnosers", "[]"))
        if order or not len(self.results):
            return order
        return sorted(self.results["diagnoser"].unique())

    def summary(self, by=None):
        """:func:`~diagnosis.campaign.metrics.summarize` of the results."""
        from .metrics import summarize

        s = summarize(self.results, by)
        order = [d for d in self.diagnosers if d in s.index.get_level_values(0)]
        return s.reindex(order, level=0) if by is not None else s.reindex(order)

    def comparable(self):
        """``(runs, results)`` without the wall-clock columns: equal between runs of a campaign."""
        runs = self.runs.drop(columns=[c for c in TIMING_COLUMNS if c in self.runs])
        res = self.results.drop(columns=[c for c in TIMING_COLUMNS if c in self.results])
        return runs, res
