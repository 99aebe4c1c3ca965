#!/usr/bin/python3
"""qcar report --html: a static page of a finished run or sweep.

  qcar_report_html.py DIR

DIR is a run (timeseries.csv, summary.json), a sweep (sweep.csv), or a
folder of runs side by side, such as deploy/run-paper.sh's out/paper/ with
its four cases. It writes DIR/report.html and copies Debian's dygraphs
beside it; a sweep's page shows its metrics against the varied keys and
links a page per run (runs/NNNN/report.html); a folder of runs draws them
over each other, with their metrics in one table. Every file is written
anew (temp file, then rename), never through a link planted in DIR. The data is embedded in the page, decimated into at
most MAX_BUCKETS buckets with the least and the greatest value of each, so
the page opens from the file system, with no server and no browser flag.
"""
import html
import json
import math
import os
import shutil
import sys

try:
    import numpy as np
except ImportError as missing:
    print(f"qcar report: error: the HTML report needs Debian's python3-numpy ({missing}); install it with: "
          "bash deploy/install-deps.sh test, or apt-get install python3-numpy", file=sys.stderr)
    sys.exit(1)

from qcar_report_data import Unreadable, fail, load_timeseries, read_sweep, run_state  # noqa: E402

MAX_BUCKETS = 2000
DYGRAPHS = "/usr/share/javascript/dygraphs"  # Debian's libjs-dygraphs
SERIES = [("body_disp", "body displacement (m)"), ("susp_travel", "suspension travel (m)"),
          ("force_cmd", "commanded force U (N)"), ("force_applied", "applied force u (N)"),
          ("body_acc", "body acceleration (m/s²)"), ("tire_load", "dynamic tire load (N)")]
METRICS = ["rms_body_acc", "rms_body_acc_wk", "peak_body_disp", "peak_susp_travel", "rms_tire_load"]
UNITS = {"rms_body_acc": "m/s²", "rms_body_acc_wk": "m/s²", "peak_body_disp": "m", "peak_susp_travel": "m",
         "rms_tire_load": "N", "modelled D": "s", "effective delay": "s", "spectral radius": ""}
# The paper's cases as deploy/run-paper.sh and qcar paper name their folders.
CASE_LABELS = {"passive": "passive", "sfc-no-delay": "SFC, no delay", "sfc-35ms": "SFC, D = 35 ms",
               "dbc-35ms": "DBC, D = 35 ms"}
COMPARED = [("body_disp", "body displacement x2 (m)"), ("force_applied", "applied force u (N)"),
            ("force_cmd", "commanded force U (N)")]


def with_unit(name):
    unit = UNITS.get(name, "")
    return f"{name} ({unit})" if unit else name


def significant(value):
    """Four significant digits, as a person reads a metric; text stays as it is."""
    return f"{value:.4g}" if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)


def write_anew(path, text=None, source=None):
    """Writes `text` (or copies `source`) to `path` through a temp file and a rename,
    which replaces a link planted at `path` instead of writing where it points."""
    temp = f"{path}.{os.getpid()}.tmp"
    try:
        if source is not None:
            shutil.copyfile(source, temp)
        else:
            with open(temp, "w", encoding="utf-8") as f:
                f.write(text)
        os.replace(temp, path)
    finally:
        if os.path.lexists(temp):
            os.unlink(temp)


def script_json(data):
    """JSON for inside <script>: no '<', '>' or '&' that could end the element."""
    return (json.dumps(data, allow_nan=False).replace("<", "\\u003c").replace(">", "\\u003e")
            .replace("&", "\\u0026"))


def short(v):
    """Six significant digits: a plot needs no more, and the page stays small."""
    return float(f"{v:.6g}")


def buckets(data):
    """[t, [min, mid, max] per series] for at most MAX_BUCKETS buckets of rows."""
    n = len(data)
    per = max(1, math.ceil(n / MAX_BUCKETS))
    rows = []
    for start in range(0, n, per):
        chunk = data[start:start + per]
        row = [short(float(chunk["t"][0]))]
        for column, _ in SERIES:
            if column not in data.dtype.names:
                row.append(None)
                continue
            lo, hi = float(np.min(chunk[column])), float(np.max(chunk[column]))
            row.append([short(lo), short((lo + hi) / 2), short(hi)] if math.isfinite(lo) and math.isfinite(hi)
                       else None)
        rows.append(row)
    return rows, per


def copy_dygraphs(into):
    for name in ("dygraph.min.js", "dygraph.min.css"):
        source = os.path.join(DYGRAPHS, name)
        if not os.path.exists(source):
            fail(f"{source} is missing: the HTML report needs Debian's dygraphs (apt-get install libjs-dygraphs)")
        write_anew(os.path.join(into, name), source=source)


def page(title, body, data, library):
    """A page that loads dygraphs from `library` (a relative path) and has REPORT = data."""
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<link rel="stylesheet" href="{library}/dygraph.min.css"><script src="{library}/dygraph.min.js"></script>
<style>body {{ font-family: sans-serif; margin: 1em 2em; color: #222; }} h1 {{ font-size: 1.3em; }}
table {{ border-collapse: collapse; margin: 0.6em 0; }} td, th {{ border: 1px solid #ccc; padding: 0.2em 0.6em; }}
.charts {{ display: grid; grid-template-columns: 1fr 1fr; gap: 1em 2em; }} .chart {{ height: 260px; }}
.caption {{ font-weight: bold; margin-top: 0.6em; }} .failed {{ color: #c00; }}</style></head>
<body>{body}
<script>const REPORT = {script_json(data)};</script>
<script>{SCRIPT}</script></body></html>
"""


SCRIPT = """
"use strict";
function draw(id, labels, rows, options) {
  new Dygraph(document.getElementById(id), rows, Object.assign({ labels: labels, legend: "always", xlabel: "t (s)" },
                                                              options || {}));
}
if (REPORT.kind === "run") {
  REPORT.series.forEach((label, i) => {
    const rows = REPORT.rows.filter(r => r[i + 1] !== null).map(r => [r[0], r[i + 1]]);
    if (rows.length > 0) draw("chart" + i, ["t", label], rows, { customBars: true });
  });
  document.getElementById("points").textContent = REPORT.rows.length;
} else if (REPORT.kind === "cases") {
  REPORT.charts.forEach((chart, i) => draw("chart" + i, ["t"].concat(REPORT.cases), chart.rows,
                                           chart.range ? { valueRange: chart.range } : {}));
} else {
  REPORT.lines.forEach((line, i) => {
    if (line.points.length > 0)
      draw("chart" + i, [REPORT.x, line.label], line.points, { xlabel: REPORT.x, drawPoints: true, logscale: line.log });
  });
}
"""


def chart_boxes(captions):
    """A captioned box per chart, chart0, chart1, ..., for SCRIPT to draw into."""
    return "".join(f'<div><div class="caption">{html.escape(c)}</div><div id="chart{i}" class="chart"></div></div>'
                   for i, c in enumerate(captions))


def cell(value):
    return f"<td>{html.escape(str(value))}</td>"


def run_page(run_dir, library="."):
    """Raises Unreadable for a torn or edited timeseries.csv."""
    data = load_timeseries(os.path.join(run_dir, "timeseries.csv"))
    try:
        with open(os.path.join(run_dir, "summary.json")) as f:
            summary = json.load(f)
    except (OSError, ValueError):
        summary = {}
    state = run_state(run_dir)
    rows, per = buckets(data)
    metrics = summary.get("metrics") or {}
    delay = summary.get("delay") or {}
    effective = delay.get("effective") or {}
    facts = [("rows", len(data)), ("rows per bucket", per),
             ("modelled D (s)", delay.get("modelled", "-")),
             ("effective delay (s)", f"mean {effective.get('mean', '-')}, min {effective.get('min', '-')}, "
                                     f"max {effective.get('max', '-')}" if effective else "-")]
    facts += [(with_unit(m), significant(metrics[m])) for m in METRICS if m in metrics]
    table = "".join(f"<tr><th>{html.escape(k)}</th>{cell(v)}</tr>" for k, v in facts)
    status = ('<p>complete</p>' if state is None else
              f'<p class="failed">incomplete: {html.escape(state)}</p>')
    charts = chart_boxes(label for _, label in SERIES)
    body = (f"<h1>qcar run: {html.escape(os.path.basename(os.path.abspath(run_dir)))}</h1>{status}"
            f"<table id=\"facts\">{table}</table>"
            f"<div>plotted points: <span id=\"points\">0</span> (the least and greatest of each bucket)</div>"
            f'<div class="charts">{charts}</div>')
    report = {"kind": "run", "series": [label for _, label in SERIES], "rows": rows}
    path = os.path.join(run_dir, "report.html")
    write_anew(path, page("qcar run " + run_dir, body, report, library))
    return path


def number(text):
    try:
        v = float(text)
        return v if math.isfinite(v) else None
    except ValueError:
        return None


def sweep_page(sweep_dir):
    rows, varied = read_sweep(os.path.join(sweep_dir, "sweep.csv"))
    written = []
    header = "".join(f"<th>{html.escape(k)}</th>" for k in varied + ["status"] + METRICS + ["run"])
    lines = []
    for row in rows:
        run_dir = os.path.join(sweep_dir, row["run_dir"])
        link = "-"
        if os.path.exists(os.path.join(run_dir, "timeseries.csv")):
            try:
                written.append(run_page(run_dir, library="../.."))
                link = f'<a href="{html.escape(row["run_dir"])}/report.html">{html.escape(row["run_dir"])}</a>'
            except Unreadable as e:  # that run is marked; the others are drawn
                link = f'<span class="failed">not drawn: {html.escape(str(e))}</span>'
                print(f"qcar report: {e}: its run is marked on the sweep's page", file=sys.stderr)
        lines.append("<tr>" + "".join(cell(row[k]) for k in varied + ["status"] + METRICS) + f"<td>{link}</td></tr>")
    # Each metric against the first varied key, over the rows where it is a number.
    x = varied[0] if varied else "run"
    plots = []
    for metric in ("rms_body_acc", "rms_tire_load", "peak_body_disp"):
        points = sorted([number(r[x]) if varied else i, number(r[metric])] for i, r in enumerate(rows)
                        if number(r[metric]) is not None and (not varied or number(r[x]) is not None))
        plots.append({"label": metric, "points": points,
                      "log": bool(points) and min(p[1] for p in points) > 0})
    charts = chart_boxes(f'{p["label"]} against {x}' for p in plots)
    body = (f"<h1>qcar sweep: {html.escape(os.path.basename(os.path.abspath(sweep_dir)))}</h1>"
            f"<p>{len(rows)} runs, varied: {html.escape(', '.join(varied) or 'nothing')}</p>"
            f'<div class="charts">{charts}</div><table id="runs"><tr>{header}</tr>{"".join(lines)}</table>')
    path = os.path.join(sweep_dir, "report.html")
    # dygraphs writes its labels as HTML: the varied key (from sweep.csv) goes escaped.
    write_anew(path, page("qcar sweep " + sweep_dir, body, {"kind": "sweep", "x": html.escape(x), "lines": plots}, "."))
    return [path] + written


def case_folders(root):
    """The runs directly in `root` (a folder with a timeseries.csv each), the paper's cases first."""
    names = sorted(n for n in os.listdir(root) if os.path.isfile(os.path.join(root, n, "timeseries.csv")))
    return [n for n in CASE_LABELS if n in names] + [n for n in names if n not in CASE_LABELS]


def cases_page(root, names):
    """The runs in `root` over each other: body displacement and forces, and one table of metrics."""
    labels, rows_of, bounded = [], [], []  # bounded: the stable runs, which set the axes
    table = []
    for name in names:
        label = CASE_LABELS.get(name, name)
        run_dir = os.path.join(root, name)
        state = run_state(run_dir)
        try:
            data = load_timeseries(os.path.join(run_dir, "timeseries.csv"))
        except Unreadable as e:
            table.append((label, None, f"not drawn: {e}"))
            continue
        labels.append(label)
        rows, _ = buckets(data)
        rows_of.append(rows)
        try:
            with open(os.path.join(run_dir, "summary.json")) as f:
                summary = json.load(f)
        except (OSError, ValueError):
            summary = {}
        table.append((label, summary, "complete" if state is None else f"incomplete: {state}"))
        bounded.append(((summary.get("stability") or {}).get("stable") is not False) and not summary.get("diverged"))
    if not labels:
        fail(f"{root}: none of its runs ({', '.join(names)}) has a readable timeseries.csv")
    charts = []
    for column, caption in COMPARED:
        i = [c for c, _ in SERIES].index(column) + 1
        merged = {}
        for k, rows in enumerate(rows_of):
            for r in rows:
                merged.setdefault(r[0], [None] * len(rows_of))[k] = r[i][1] if r[i] is not None else None
        # The axes fit the stable runs; an unstable one that grows without bound leaves them.
        peak = max((abs(r[i][j]) for k, rows in enumerate(rows_of) if bounded[k] for r in rows
                    if r[i] is not None for j in (0, 2)), default=0.0)
        left = [labels[k] for k in range(len(labels)) if not bounded[k]]
        if left and peak > 0:
            caption += f" (axes fit the stable runs; {', '.join(left)} leaves them)"
        charts.append({"caption": caption, "rows": [[t] + v for t, v in sorted(merged.items())],
                       "range": [-1.2 * peak, 1.2 * peak] if left and peak > 0 else None})
    header = "".join(f"<th>{html.escape(h)}</th>" for h in
                     ["case", "status"] + [with_unit(m) for m in METRICS] + ["spectral radius", "stable"])
    lines = []
    for label, summary, status in table:
        metrics = (summary or {}).get("metrics") or {}
        stability = (summary or {}).get("stability") or {}
        radius = stability.get("spectral_radius")
        stable = stability.get("stable")
        values = [significant(metrics[m]) if m in metrics else "-" for m in METRICS]
        values += [f"{radius:.6f}" if isinstance(radius, (int, float)) else "-",
                   "-" if stable is None else ("yes" if stable else "no")]
        lines.append("<tr>" + cell(label) + cell(status) + "".join(cell(v) for v in values) + "</tr>")
    boxes = chart_boxes(c["caption"] for c in charts)
    body = (f"<h1>qcar runs compared: {html.escape(os.path.basename(os.path.abspath(root)))}</h1>"
            f"<p>{len(labels)} runs over each other: {html.escape(', '.join(labels))}</p>"
            f'<table id="metrics"><tr>{header}</tr>{"".join(lines)}</table><div class="charts">{boxes}</div>')
    path = os.path.join(root, "report.html")
    report = {"kind": "cases", "cases": [html.escape(label) for label in labels],
              "charts": [{"rows": c["rows"], "range": c["range"]} for c in charts]}
    write_anew(path, page("qcar runs " + root, body, report, "."))
    return path


def main():
    if len(sys.argv) != 2:
        fail("usage: qcar report --html DIR")
    root = sys.argv[1]
    if not os.path.isdir(root):
        fail(f"{root}: not a directory")
    if os.path.exists(os.path.join(root, "sweep.csv")):
        copy_dygraphs(root)
        written = sweep_page(root)
    elif os.path.exists(os.path.join(root, "timeseries.csv")):
        copy_dygraphs(root)
        written = [run_page(root)]
    elif case_folders(root):
        copy_dygraphs(root)
        written = [cases_page(root, case_folders(root))]
    else:
        fail(f"{root}: no timeseries.csv, sweep.csv or runs in its folders to report on (--html takes a run, a "
             "sweep, or a folder of runs such as out/paper)")
    for path in written:
        print(path)


if __name__ == "__main__":
    try:
        main()
    except Unreadable as e:
        fail(str(e))
    except (OSError, ValueError, KeyError, IndexError) as e:
        fail(f"{sys.argv[-1]}: cannot read what is there: {type(e).__name__}: {e}")
