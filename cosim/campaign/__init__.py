"""Campaigns: many co-simulation runs of the maneuvers over a grid of FMU parameters, CommonRoad
vehicles and road frictions, on Dask (`make campaign CAMPAIGN=campaigns/<file>.toml`, that is
`python -m cosim.campaign <file>`), with a full factorial or an optuna search.

    from cosim.campaign import run_campaign
    summary = run_campaign("campaigns/vehicles_mu_sc.toml", workers=2)

The file format is in `spec` (load_campaign); the worker side in `worker` (the FMU loaded once per
worker process, one run with its metrics: cosim.metrics.run_metrics); the Dask and optuna loops in
`execute`; the CSV files and index.html in `report`. Output: out/campaigns/<file stem>/.
"""

from __future__ import annotations

import math
import os
import pathlib
import time
from dataclasses import dataclass

from ..loop import FMU_INPUTS, OPTIONAL_INPUTS
from ..metrics import figures
from ..paths import FMU_PATH, ROOT
from . import report as rep
from .execute import Progress, dask_client, run_factorial, run_search, ship_fmu
from .spec import Campaign, CampaignError, load_campaign

__all__ = ["Campaign", "CampaignError", "Summary", "check_campaign", "load_campaign", "run_campaign"]


@dataclass
class Summary:
    """What run_campaign did: the output folder, the rows of results.csv, the runs' raw results,
    the best points, the worker count and times (s)."""

    out: pathlib.Path
    campaign: Campaign
    columns: list
    rows: list
    results: list
    best: list
    workers: int
    wall: float
    run_time: float
    calibration: list


def check_campaign(campaign, fmu_path):
    """Checks the grid's FMU names against the FMU's model description and the objectives' metrics
    against the maneuvers' figures; raises CampaignError."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu_path), validate=False)
    names = {v.name: v for v in md.modelVariables}
    driven = set(FMU_INPUTS) | set(OPTIONAL_INPUTS)
    for n in campaign.fmu_names():
        if n not in names:
            raise CampaignError(f"[grid] {n}: the FMU has no variable of that name")
        if n in driven:
            raise CampaignError(f"[grid] {n}: the harness sets it every step")
        if n == "ParamsFile":
            raise CampaignError("[grid] ParamsFile: the layout is the maneuver's (`layout`)")
    keys = set()
    for _, _, man in campaign.maneuver_runs():
        keys |= {k for f in figures(man.plot) for k in f.keys()}
    for o in campaign.objectives:
        for m in [o.metric] + [c.metric for c in o.constraints]:
            if m not in keys:
                raise CampaignError(f"[[objective]] {m}: not a metric of these maneuvers ({', '.join(sorted(keys))})")


def _loadavg():
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "?"


def run_campaign(path, fmu_path=None, workers=None, scheduler=None, out=None, progress=True, log=print):
    """Runs the campaign file `path` (a LocalCluster of `workers` processes, or the workers of the
    scheduler at `scheduler`), writes out/campaigns/<stem>/ (or `out`) and returns a Summary."""
    campaign = load_campaign(path)
    fmu_path = pathlib.Path(fmu_path or FMU_PATH)
    if not fmu_path.is_file():
        raise CampaignError(f"{fmu_path} not found: run `make fmu` first")
    check_campaign(campaign, fmu_path)
    out = pathlib.Path(out) if out else ROOT / "out" / "campaigns" / campaign.name
    out.mkdir(parents=True, exist_ok=True)
    load_start = _loadavg()
    t0 = time.perf_counter()
    n_runs = len(campaign.maneuver_runs())
    with dask_client(workers, scheduler) as client:
        n_workers = len(client.nthreads())
        ref = ship_fmu(client, fmu_path)
        if campaign.search:
            total = n_runs * campaign.search.trials * math.prod(len(a.values) for a in campaign.list_axes)
        else:
            tasks = campaign.factorial_tasks()
            total = len(tasks)
        log(
            f"campaign {campaign.name}: {total} runs on {n_workers} workers"
            + (f" of {scheduler}" if scheduler else " (LocalCluster)")
            + (f", optuna search, {campaign.search.trials} trials per study" if campaign.search else "")
        )
        bar = Progress(total) if progress else None
        t1 = time.perf_counter()
        if campaign.search:
            studies, tasks, results = run_search(client, campaign, ref, bar)
        else:
            studies, results = None, run_factorial(client, tasks, ref, bar)
        run_time = time.perf_counter() - t1
        if bar:
            bar.close()
    wall = time.perf_counter() - t0
    return _write(out, campaign, tasks, results, studies, n_workers, scheduler, wall, run_time, load_start, ref, log)


def _write(out, campaign, tasks, results, studies, n_workers, scheduler, wall, run_time, load_start, ref, log):
    labels, metrics, rows = rep.table(tasks, results)
    columns = labels + metrics + ["status"]
    rep.write_csv(out / "results.csv", columns, rows)
    timing = [{**t.labels, "wall_time_s": res["wall_time"], "worker": res["worker"], "pid": res["pid"]}
              for t, res in zip(tasks, results, strict=True)]  # fmt: skip
    rep.write_csv(out / "timing.csv", [*labels, "wall_time_s", "worker", "pid"], timing)
    for r, t in zip(rows, timing, strict=True):
        r["wall time [s]"] = t["wall_time_s"]
        r["_study"] = None
    names = rep.metric_labels()
    head = [
        ("campaign file", str(campaign.path)),
        ("mode", "optuna search" if campaign.search else "full factorial"),
        ("maneuvers", ", ".join(campaign.maneuvers) + (" ([short] variants)" if campaign.short else "")),
        ("runs", f"{len(rows)} ({sum(r['status'] == 'ok' for r in rows)} ok)"),
        ("workers", f"{n_workers}" + (f" of {scheduler}" if scheduler else " (LocalCluster, 1 thread each)")),
        ("wall time", f"{wall:.1f} s ({run_time:.1f} s running the runs)"),
        ("load average at the start (1, 5, 15 min)", load_start),
        ("FMU", f"{ref.path} (SHA-256 {ref.sha256[:16]}…)"),
    ]
    sections, best, calibration = [], [], []
    legend = "".join(
        f"<tr><td>{rep.html.escape(k)}</td><td>{rep.html.escape(names.get(k, ''))}</td></tr>" for k in metrics
    )
    metric_help = f"<h2>Metrics</h2><table><tr><th>column</th><th>what (make demo's row)</th></tr>{legend}</table>"
    if campaign.search is None:
        pts = rep.points(tasks, results, lambda t: t.key[0])
        obj_rows = []
        for o in campaign.objectives:
            b = rep.best_point(o, pts)
            if b is None:
                obj_rows.append(
                    {"objective": o.label, "constraints": ", ".join(map(str, o.constraints)), "best": "none feasible"}
                )
                best.append((o, None))
                continue
            p, value, viol = b
            first = pts[p][0][0].labels
            point = {a.name: first[a.name] for a in campaign.axes}
            best.append((o, {"point": point, "value": value}))
            obj_rows.append(
                {
                    "objective": o.label,
                    "constraints": ", ".join(map(str, o.constraints)) or "-",
                    "best": rep.short(value),
                    "at": ", ".join(f"{k} = {rep.fmt(v)}" for k, v in point.items()),
                }
            )
        if campaign.objectives:
            sections.append("<h2>Best grid point per objective</h2>")
            sections.append(
                "<p>A point is all the runs at one grid point (every maneuver and run); the objective's"
                " aggregate over them, feasible when every constraint holds for every run and every run ended ok.</p>"
            )
            sections.append(rep.html_table(["objective", "constraints", "best", "at"], obj_rows, str))
        dims = [a.name for a in campaign.axes] + ["maneuver", "run"]
        maps = rep.heatmaps(out, rows, dims, metrics, campaign.heatmap)
        sections.append(metric_help)
        if maps:
            sections.append(f"<h2>Heatmaps</h2><p>Each metric over {maps[0][2]} x {maps[0][3]}.</p>")
            sections += [f"<h3>{rep.html.escape(k)}</h3><img src='{n}' alt='{n}'>" for k, n, _, _ in maps]
    else:
        obj = campaign.objectives[0]
        for r, t in zip(rows, tasks, strict=True):
            r["_study"] = t.key[0]
        pts = rep.points(tasks, results, lambda t: (t.key[0], t.key[1]))
        trial_rows = []
        for (k, n), members in pts.items():
            value, viol = obj.evaluate([res for _, res in members])
            frozen = studies[k][1].trials[n]
            lab = members[0][0].labels
            tr = {a.name: lab[a.name] for a in campaign.list_axes}
            tr.update({"trial": n, **{a.name: lab[a.name] for a in campaign.range_axes}})
            tr.update({obj.label: value, "value": value, "study": k})
            for c, v in zip(obj.constraints, viol, strict=False):
                tr[str(c)] = v
            tr["runs not ok"] = int(viol[-1])
            tr["feasible"] = not math.isnan(value) and all(v <= 0 for v in viol)
            tr["state"] = frozen.state.name
            trial_rows.append(tr)
        tcols = (
            [a.name for a in campaign.list_axes]
            + ["trial"]
            + [a.name for a in campaign.range_axes]
            + [obj.label]
            + [str(c) for c in obj.constraints]
            + ["runs not ok", "feasible", "state"]
        )
        rep.write_csv(out / "trials.csv", tcols, trial_rows)
        cal_rows = []
        for k, (fixed, _) in enumerate(studies):
            mine = {p: m for p, m in pts.items() if p[0] == k}
            b = rep.best_point(obj, mine)
            row = {**fixed, "trials": campaign.search.trials}
            row["feasible"] = sum(t["feasible"] for t in trial_rows if t["study"] == k)
            if b is None:
                row[obj.label] = "none feasible"
                best.append((obj, None))
            else:
                (_, n), value, viol = b
                lab = mine[(k, n)][0][0].labels
                params = {a.name: lab[a.name] for a in campaign.range_axes}
                row.update({"best trial": n, **params, obj.label: value})
                runs = [res for _, res in mine[(k, n)]]
                for c in obj.constraints:  # the worst run's value of each constrained metric
                    worst = max if c.op == "<=" else min
                    name = f"{worst.__name__} {c.metric}"
                    if name != f"{obj.aggregate} {obj.metric}":
                        row[name] = worst(res["metrics"].get(c.metric, float("nan")) for res in runs)
                for o in campaign.objectives[1:]:
                    row[o.label] = o.evaluate(runs)[0]
                best.append((obj, {"point": {**fixed, **params}, "value": value, "trial": n}))
            cal_rows.append(row)
            calibration.append(row)
        ccols = list(dict.fromkeys(c for r in cal_rows for c in r))
        sections.append(f"<h2>Best trial per study ({rep.html.escape(obj.label)})</h2>")
        sections.append(
            f"<p>Constraints (every run of a trial): {rep.html.escape(', '.join(map(str, obj.constraints)) or '-')},"
            " and every run ends ok. TPESampler(seed="
            f"{campaign.search.seed}), {campaign.search.parallel} trials in flight per study.</p>"
        )
        sections.append(rep.html_table(ccols, cal_rows, rep.short))
        sections.append(metric_help)
        sections += [f"<h3>{rep.html.escape(t)}</h3><img src='{n}' alt='{n}'>" for t, n in
                     rep.search_plots(out, campaign, studies, trial_rows, metrics, rows)]  # fmt: skip
        sections.append("<h2>Trials</h2>" + rep.html_table(tcols, trial_rows, rep.short))
    sections.append("<h2>Runs</h2><p>results.csv, with each run's wall time (timing.csv).</p>")
    sections.append(rep.html_table([*columns[:-1], "status", "wall time [s]"], rows, rep.short))
    rep.write_index(out, campaign=campaign, source=campaign.path.read_text(), head=head, sections=sections)
    for k, v in head:
        log(f"  {k}: {v}")
    for o, b in best:
        if b is None:
            log(f"  best, {o.label}: none feasible")
        else:
            at = ", ".join(f"{k} = {rep.short(v)}" for k, v in b["point"].items())
            log(f"  best, {o.label}: {rep.short(b['value'])} at {at}")
    log(f"  wrote {out}/results.csv and index.html")
    clean = [{k: v for k, v in r.items() if k in columns} for r in rows]
    return Summary(out, campaign, columns, clean, results, best, n_workers, wall, run_time, calibration)
