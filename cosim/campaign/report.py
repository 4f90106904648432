"""The campaign's output: results.csv (one row per run: the swept values, every metric, status;
the same bytes whatever the worker count), timing.csv (wall time and worker per run), trials.csv
(a search's trials), and index.html with the table, one heatmap per metric over two swept axes
(matplotlib PNGs) and the best point per objective."""

from __future__ import annotations

import csv
import html
import itertools
import math
import re

from ..metrics import FIGURES

# ------------------------------------------------------------------------------------ the table


def fmt(v):
    """A value as results.csv writes it: floats as Python's shortest exact repr, NaN empty,
    booleans true/false."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def table(tasks, results):
    """(label columns, metric columns, rows): rows are dicts, in the tasks' order."""
    labels = list(tasks[0].labels) if tasks else []
    metrics = []
    for res in results:
        metrics += [k for k in res["metrics"] if k not in metrics]
    rows = []
    for t, res in zip(tasks, results, strict=True):
        row = dict(t.labels)
        row.update({k: res["metrics"].get(k, float("nan")) for k in metrics})
        row["status"] = res["status"]
        rows.append(row)
    return labels, metrics, rows


def write_csv(path, columns, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow([fmt(r.get(c, "")) for c in columns])


def metric_labels():
    """{metric key: the demo's label}."""
    out = {}
    for figs in FIGURES.values():
        for f in figs:
            keys = f.keys()
            for i, k in enumerate(keys):
                out.setdefault(k, f.label if len(keys) == 1 else f"{f.label}: value {i + 1} of {len(keys)}")
    return out


def numeric(rows, key):
    vals = [r[key] for r in rows if isinstance(r[key], int | float) and not isinstance(r[key], bool)]
    return any(not math.isnan(v) for v in vals) and len(vals) == len(rows)


# ------------------------------------------------------------------------------------ objectives


def points(tasks, results, group):
    """{point: [(task, result)]}, points in order; `group(task)` names a task's point."""
    out = {}
    for t, res in zip(tasks, results, strict=True):
        out.setdefault(group(t), []).append((t, res))
    return out


def best_point(objective, pts):
    """(point, value, violations) of the best feasible point, the first of equal ones; None if
    no point is feasible."""
    best = None
    for p, members in pts.items():
        value, viol = objective.evaluate([res for _, res in members])
        if any(v > 0 for v in viol) or math.isnan(value):
            continue
        if best is None or objective.better(value, best[1]):
            best = (p, value, viol)
    return best


# ------------------------------------------------------------------------------------ plots


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _safe(name):
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def heatmaps(out, rows, dims, metrics, axes=None, max_facets=12):
    """One PNG per numeric metric: the metric over two swept dimensions (`axes`, else the first two
    of `dims` with more than one value), one panel per combination of the other varying
    dimensions; a failed run's cell is marked x. Returns [(metric, file name, x, y)]."""
    plt = _plt()
    import numpy as np

    distinct = {d: list(dict.fromkeys(r[d] for r in rows)) for d in dims}
    varying = [d for d in dims if len(distinct[d]) > 1]
    if axes is None:
        axes = (varying + [d for d in dims if d not in varying])[:2]
    if len(axes) < 2 or not rows:
        return []
    x, y = axes
    others = [d for d in varying if d not in axes]
    facets = list(itertools.product(*(distinct[d] for d in others)))[:max_facets]
    made = []
    for key in metrics:
        if not numeric(rows, key):
            continue
        grids = []
        for fv in facets:
            sel = [r for r in rows if all(r[d] == v for d, v in zip(others, fv, strict=True))]
            g = np.full((len(distinct[y]), len(distinct[x])), np.nan)
            bad = np.zeros(g.shape, bool)
            for r in sel:
                i, j = distinct[y].index(r[y]), distinct[x].index(r[x])
                g[i, j] = r[key]
                bad[i, j] = r["status"] != "ok"
            grids.append((fv, g, bad))
        finite = np.concatenate([g[np.isfinite(g)] for _, g, _ in grids])
        if finite.size == 0:
            continue
        vmin, vmax = float(finite.min()), float(finite.max())
        n = len(grids)
        ncol = min(n, 3)
        nrow = math.ceil(n / ncol)
        w = max(3.2, 0.9 * len(distinct[x]) + 1.6)
        h = max(2.6, 0.55 * len(distinct[y]) + 1.6)
        fig, axs = plt.subplots(
            nrow, ncol, figsize=(w * ncol + 1.2, h * nrow + 0.4), squeeze=False, layout="constrained"
        )
        span = vmax - vmin if vmax > vmin else 1.0
        for k, (fv, g, bad) in enumerate(grids):
            ax = axs[k // ncol, k % ncol]
            im = ax.imshow(g, cmap="viridis", vmin=vmin, vmax=vmin + span, aspect="auto")
            for i, j in itertools.product(range(g.shape[0]), range(g.shape[1])):
                txt = "" if math.isnan(g[i, j]) else f"{g[i, j]:.4g}"
                dark = not math.isnan(g[i, j]) and (g[i, j] - vmin) / span < 0.5
                color = "r" if bad[i, j] else ("w" if dark else "k")
                ax.text(j, i, txt + (" x" if bad[i, j] else ""), ha="center", va="center", fontsize=7, color=color)
            ax.set_xticks(range(len(distinct[x])), [fmt(v) for v in distinct[x]], fontsize=7)
            ax.set_yticks(range(len(distinct[y])), [fmt(v) for v in distinct[y]], fontsize=7)
            ax.set_xlabel(x, fontsize=8)
            ax.set_ylabel(y, fontsize=8)
            ax.set_title(", ".join(f"{d}={fmt(v)}" for d, v in zip(others, fv, strict=True)), fontsize=8)
        for k in range(n, nrow * ncol):
            axs[k // ncol, k % ncol].axis("off")
        fig.colorbar(im, ax=axs, shrink=0.9).set_label(key, fontsize=8)
        fig.suptitle(key + ("  (x: the run did not end ok)" if any(b.any() for _, _, b in grids) else ""), fontsize=9)
        name = f"heat_{_safe(key)}.png"
        fig.savefig(out / name, dpi=80)
        plt.close(fig)
        made.append((key, name, x, y))
    return made


def search_plots(out, campaign, studies, trial_rows, metrics, rows):
    """The search's history (objective per trial, best so far) and, per metric, the trials over
    the first two searched axes coloured by the metric (the objective's aggregate over a trial's
    runs). Returns [(title, file name)]."""
    plt = _plt()
    obj = campaign.objectives[0]
    agg = {"max": max, "min": min, "mean": lambda v: sum(v) / len(v)}[obj.aggregate]
    n = len(studies)
    ncol = min(n, 3)
    nrow = math.ceil(n / ncol)
    made = []
    fig, axs = plt.subplots(nrow, ncol, figsize=(5 * ncol, 3.2 * nrow), squeeze=False)
    for k, (fixed, _) in enumerate(studies):
        ax = axs[k // ncol, k % ncol]
        tr = [t for t in trial_rows if t["study"] == k]
        feas = [t for t in tr if t["feasible"]]
        inf = [t for t in tr if not t["feasible"] and not math.isnan(t["value"])]
        ax.plot([t["trial"] for t in inf], [t["value"] for t in inf], "x", color="0.6", label="infeasible")
        ax.plot([t["trial"] for t in feas], [t["value"] for t in feas], "o", ms=4, label="feasible")
        best, xs, ys = None, [], []
        for t in tr:
            if t["feasible"] and (best is None or obj.better(t["value"], best)):
                best = t["value"]
            if best is not None:
                xs.append(t["trial"])
                ys.append(best)
        ax.step(xs, ys, where="post", color="k", lw=1, label="best so far")
        ax.set_title(", ".join(f"{a}={fmt(v)}" for a, v in fixed.items()) or "study", fontsize=8)
        ax.set_xlabel("trial", fontsize=8)
        ax.set_ylabel(obj.label, fontsize=8)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    for k in range(n, nrow * ncol):
        axs[k // ncol, k % ncol].axis("off")
    fig.tight_layout()
    fig.savefig(out / "search_history.png", dpi=80)
    plt.close(fig)
    made.append(("search history", "search_history.png"))
    rax = campaign.range_axes
    if not rax:
        return made
    xa = rax[0]
    ya = rax[1] if len(rax) > 1 else None
    feasible = {(t["study"], t["trial"]): t["feasible"] for t in trial_rows}
    best = {}
    for t in trial_rows:
        if t["feasible"] and (t["study"] not in best or obj.better(t["value"], best[t["study"]]["value"])):
            best[t["study"]] = t
    for key in metrics:
        if not numeric(rows, key):
            continue
        fig, axs = plt.subplots(nrow, ncol, figsize=(5 * ncol, 3.6 * nrow), squeeze=False)
        for k, (fixed, _) in enumerate(studies):
            ax = axs[k // ncol, k % ncol]
            by_trial = {}
            for r in rows:
                if r["_study"] == k:
                    by_trial.setdefault(r["trial"], []).append(r)
            pts = {True: ([], [], []), False: ([], [], [])}
            for n, rs in by_trial.items():
                vals = [r[key] for r in rs]
                if any(math.isnan(v) for v in vals):
                    continue
                v = agg(vals)
                px, py, pc = pts[feasible[(k, n)]]
                px.append(rs[0][xa.name])
                py.append(rs[0][ya.name] if ya else v)
                pc.append(v)
            allc = pts[True][2] + pts[False][2]
            lim = dict(vmin=min(allc), vmax=max(allc)) if allc else {}
            sc = ax.scatter(*pts[True][:2], c=pts[True][2], cmap="viridis", s=22, label="feasible", **lim)
            ax.scatter(*pts[False][:2], c=pts[False][2], cmap="viridis", s=22, marker="x", label="infeasible", **lim)
            b = best.get(k)
            if b is not None:
                ax.plot(b[xa.name], b[ya.name] if ya else agg([r[key] for r in by_trial[b["trial"]]]), "r*", ms=12,
                        mfc="none", label="best")  # fmt: skip
            ax.legend(fontsize=6)
            fig.colorbar(sc, ax=ax).set_label(f"{obj.aggregate} {key}", fontsize=7)
            ax.set_xlabel(xa.name, fontsize=8)
            ax.set_ylabel(ya.name if ya else key, fontsize=8)
            if xa.log:
                ax.set_xscale("log")
            if ya is not None and ya.log:
                ax.set_yscale("log")
            ax.set_title(", ".join(f"{a}={fmt(v)}" for a, v in fixed.items()) or "study", fontsize=8)
        for k in range(n, nrow * ncol):
            axs[k // ncol, k % ncol].axis("off")
        fig.suptitle(f"{key}: the trials over {xa.name}" + (f" x {ya.name}" if ya else ""), fontsize=9)
        fig.tight_layout()
        name = f"trials_{_safe(key)}.png"
        fig.savefig(out / name, dpi=80)
        plt.close(fig)
        made.append((key, name))
    return made


# ------------------------------------------------------------------------------------ html


def html_table(columns, rows, fmtf=fmt):
    parts = ["<table><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in columns) + "</tr>"]
    for r in rows:
        cls = "" if r.get("status", "ok") == "ok" else " class='bad'"
        parts.append(f"<tr{cls}>" + "".join(f"<td>{html.escape(fmtf(r.get(c, '')))}</td>" for c in columns) + "</tr>")
    parts.append("</table>")
    return "\n".join(parts)


def short(v):
    """A value for the eye: 4 significant digits."""
    if isinstance(v, float) and not math.isnan(v):
        return f"{v:.4g}"
    return fmt(v)


CSS = (
    "<style>body{font-family:sans-serif;max-width:1500px;margin:auto}table{border-collapse:collapse;margin:6px 0}"
    "td,th{border:1px solid #ccc;padding:2px 6px;font-size:12px}tr.bad td{background:#fdd}img{max-width:100%}"
    "pre{background:#f6f6f6;padding:6px;font-size:12px}</style>"
)


def write_index(out, *, campaign, source, head, sections):
    """index.html: a header (list of (name, value)), the campaign file, then `sections` (html)."""
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(campaign.title)}</title>",
        f"{CSS}</head><body>",
        f"<h1>Campaign {html.escape(campaign.name)}: {html.escape(campaign.title)}</h1>",
        "<table>"
        + "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(str(v))}</td></tr>" for k, v in head)
        + "</table>",
        *sections,
        f"<h2>The campaign file</h2><pre>{html.escape(source)}</pre>",
        "</body></html>",
    ]
    (out / "index.html").write_text("\n".join(parts))
