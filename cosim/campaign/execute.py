"""Running a campaign on Dask: a LocalCluster of worker processes, or the workers of an existing
scheduler; the FMU shipped to every worker; the full factorial, or an optuna search (ask/tell, one
study per combination of the list axes) whose trials' runs are Dask futures."""

from __future__ import annotations

import contextlib
import logging
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field

from .spec import RunTask, apply_point
from .worker import FmuRef, fmu_ref, one_line, run_task


class Progress:
    """A progress bar on stderr: runs done / total, elapsed time and an estimate of the time left
    (the mean time per finished run so far, times the runs left)."""

    def __init__(self, total, stream=None, width=30):
        self.total, self.done, self.width = total, 0, width
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self._last_tenth = -1
        self._draw("")

    @staticmethod
    def _clock(s):
        s = round(s)
        return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"

    def _draw(self, label):
        el = time.perf_counter() - self.t0
        eta = el / self.done * (self.total - self.done) if self.done else float("nan")
        k = int(self.width * self.done / max(self.total, 1))
        left = self._clock(eta) if not math.isnan(eta) else "?"
        line = (
            f"[{'#' * k}{'.' * (self.width - k)}] {self.done}/{self.total} runs  {self._clock(el)} elapsed, {left} left"
        )
        if label:
            line += f"  {label}"
        if self.tty:
            cols = shutil.get_terminal_size().columns - 1
            self.stream.write("\r" + line[:cols].ljust(cols))
        else:  # a log file: one line per tenth
            tenth = 10 * self.done // max(self.total, 1)
            if tenth == self._last_tenth:
                return
            self._last_tenth = tenth
            self.stream.write(line + "\n")
        self.stream.flush()

    def update(self, label=""):
        self.done += 1
        self._draw(label)

    def close(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


@contextlib.contextmanager
def dask_client(workers=None, scheduler=None, timeout=60):
    """A distributed.Client: of the scheduler at `scheduler` (tcp://host:port; its workers run the
    campaign), else of a LocalCluster with `workers` worker processes (default: the CPU count), one
    thread each."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler, timeout=timeout)
        try:
            client.wait_for_workers(1, timeout=timeout)
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    # one run per worker at a time: the scheduler keeps the rest queued, so the last runs go to the
    # worker that is free (the default 1.1 hands a second run to a busy single-thread worker)
    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR
        )
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def ship_fmu(client, fmu_path):
    """Uploads the FMU to every worker (and to workers that join later): distributed's UploadFile
    worker plugin, which Client.upload_file uses, under a name with the FMU's hash. Returns the
    FmuRef the runs carry."""
    import tempfile

    from distributed.diagnostics.plugin import UploadFile

    ref = fmu_ref(fmu_path)
    with tempfile.TemporaryDirectory() as d:
        copy = os.path.join(d, ref.name)
        shutil.copyfile(fmu_path, copy)
        client.register_plugin(UploadFile(copy, load=False), name=f"evpropulsion-fmu-{ref.sha256[:16]}")
    return ref


def _failed(task, e):
    """The result of a run that Dask could not run (its worker died three times running it, or
    the scheduler or a worker could not unpickle it: another environment)."""
    from distributed import KilledWorker

    what = "worker lost" if isinstance(e, KilledWorker) else "not run"
    return {
        "key": task.key,
        "status": one_line(f"{what}: {type(e).__name__}: {e}"),
        "metrics": {},
        "wall_time": float("nan"),
        "pid": 0,
        "worker": "",
        "loads": 0,
    }


def _label(task):
    lab = task.labels
    parts = [f"{lab['maneuver']}:{lab['run']}"] + [
        f"{k}={v}" for k, v in lab.items() if k not in ("maneuver", "run", "trial")
    ]
    return " ".join(parts)


def run_factorial(client, tasks, ref: FmuRef, progress=None):
    """Every task on the workers; returns their results in the tasks' order."""
    from distributed import as_completed

    futures = {client.submit(run_task, t, ref, pure=False): t for t in tasks}
    out = {}
    for fut in as_completed(futures):
        t = futures[fut]
        try:
            res = fut.result()
        except Exception as e:  # the worker died (three times) running it
            res = _failed(t, e)
        out[t.key] = res
        if progress:
            progress.update(_label(t))
    return [out[t.key] for t in tasks]


# ------------------------------------------------------------------------------------ the search


@dataclass
class _Trial:
    trial: object
    params: dict
    tasks: list
    results: dict = field(default_factory=dict)


@dataclass
class _Study:
    index: int
    fixed: dict
    study: object
    asked: int = 0
    told: int = 0
    trials: dict = field(default_factory=dict)


def run_search(client, campaign, ref: FmuRef, progress=None):
    """optuna's ask/tell on the campaign's first objective: one study per combination of the list
    axes, each a seeded TPESampler over the range axes with `parallel` trials in flight. A trial is
    the runs of every maneuver at its point, each a Dask future; trials are told in their order,
    and trial n is asked right after trial n - parallel was told, so what each study sees when it
    asks is the same whatever the worker count or the order the runs finish in.
    Returns (studies, tasks, results): per study (its fixed values, the optuna Study), and every
    run's RunTask and result, sorted by study, trial, maneuver and run."""
    import itertools

    import optuna
    from distributed import as_completed
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    search, obj = campaign.search, campaign.objectives[0]
    mruns = campaign.maneuver_runs()
    fixed_axes = campaign.list_axes
    combos = list(itertools.product(*(a.values for a in fixed_axes)))

    studies = []
    for i, combo in enumerate(combos):
        sampler = optuna.samplers.TPESampler(seed=search.seed, n_startup_trials=search.startup_trials)
        study = optuna.create_study(direction=obj.direction, sampler=sampler, study_name=f"{campaign.name}-{i}")
        studies.append(_Study(i, dict(zip([a.name for a in fixed_axes], combo, strict=True)), study))

    ac = as_completed()
    meta = {}

    def ask(st):
        trial = st.study.ask()
        params = {a.name: trial.suggest_float(a.name, a.low, a.high, log=a.log) for a in campaign.range_axes}
        point = {**st.fixed, **params}
        tasks = []
        for j, (stem, run, man) in enumerate(mruns):
            labels = {**st.fixed, "trial": trial.number, **params, "maneuver": stem, "run": run}
            tasks.append(RunTask((st.index, trial.number, j), labels, apply_point(man, point, campaign.duration)))
        st.trials[trial.number] = _Trial(trial, params, tasks)
        st.asked += 1
        for t in tasks:
            fut = client.submit(run_task, t, ref, pure=False)
            meta[fut.key] = (st, trial.number, t)
            ac.add(fut)

    def tell(st, tr):
        results = [tr.results[t.key] for t in tr.tasks]
        value, viol = obj.evaluate(results)
        for name, v in zip([*map(str, obj.constraints), "runs not ok"], viol, strict=True):
            tr.trial.set_constraint(name, v)  # feasible when every one is <= 0
        if math.isnan(value):
            st.study.tell(tr.trial, state=TrialState.FAIL)
        else:
            st.study.tell(tr.trial, value)
        st.told += 1

    for st in studies:
        for _ in range(min(search.parallel, search.trials)):
            ask(st)
    for fut in ac:
        st, n, t = meta.pop(fut.key)
        try:
            res = fut.result()
        except Exception as e:
            res = _failed(t, e)
        tr = st.trials[n]
        tr.results[t.key] = res
        if progress:
            progress.update(_label(t))
        while st.told in st.trials and len(st.trials[st.told].results) == len(st.trials[st.told].tasks):
            tell(st, st.trials[st.told])
            if st.asked < search.trials:
                ask(st)
    tasks, results = [], []
    for st in studies:
        for n in sorted(st.trials):
            tr = st.trials[n]
            for t in tr.tasks:
                tasks.append(t)
                results.append(tr.results[t.key])
    return [(st.fixed, st.study) for st in studies], tasks, results
