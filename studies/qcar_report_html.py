#!/usr/bin/python3
"""qcar report --html: a static page of a finished run or sweep.

  qcar_report_html.py DIR

DIR is a run (timeseries.csv, summary.json) or a sweep (sweep.csv). It
writes DIR/report.html and copies Debian's dygraphs beside it; a sweep's
page shows its metrics against the varied keys and links a page per run
(runs/NNNN/report.html). The data is embedded in the page, decimated into at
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

from qcar_report_data import fail, read_sweep, read_timeseries, run_state  # noqa: E402

MAX_BUCKETS = 2000
DYGRAPHS = "/usr/share/javascript/dygraphs"  # Debian's libjs-dygraphs
SERIES = [("body_disp", "body displacement (m)"), ("susp_travel", "suspension travel (m)"),
          ("force_cmd", "commanded force U (N)"), ("force_applied", "applied force u (N)"),
          ("body_acc", "body acceleration (m/s²)"), ("tire_load", "dynamic tire load (N)")]
METRICS = ["rms_body_acc", "rms_body_acc_wk", "peak_body_disp", "peak_susp_travel", "rms_tire_load"]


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
        shutil.copyfile(source, os.path.join(into, name))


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
<script>const REPORT = {json.dumps(data, allow_nan=False)};</script>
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
} else {
  REPORT.lines.forEach((line, i) => {
    if (line.points.length > 0)
      draw("chart" + i, [REPORT.x, line.label], line.points, { xlabel: REPORT.x, drawPoints: true, logscale: line.log });
  });
}
"""


def cell(value):
    return f"<td>{html.escape(str(value))}</td>"


def run_page(run_dir, library="."):
    data = read_timeseries(os.path.join(run_dir, "timeseries.csv"))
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
    facts += [(m, metrics[m]) for m in METRICS if m in metrics]
    table = "".join(f"<tr><th>{html.escape(k)}</th>{cell(v)}</tr>" for k, v in facts)
    status = ('<p>complete</p>' if state is None else
              f'<p class="failed">incomplete: {html.escape(state)}</p>')
    charts = "".join(f'<div><div class="caption">{html.escape(label)}</div><div id="chart{i}" class="chart"></div></div>'
                     for i, (_, label) in enumerate(SERIES))
    body = (f"<h1>qcar run: {html.escape(os.path.basename(os.path.abspath(run_dir)))}</h1>{status}"
            f"<table id=\"facts\">{table}</table>"
            f"<div>plotted points: <span id=\"points\">0</span> (the least and greatest of each bucket)</div>"
            f'<div class="charts">{charts}</div>')
    report = {"kind": "run", "series": [label for _, label in SERIES], "rows": rows}
    path = os.path.join(run_dir, "report.html")
    with open(path, "w") as f:
        f.write(page("qcar run " + run_dir, body, report, library))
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
            written.append(run_page(run_dir, library="../.."))
            link = f'<a href="{html.escape(row["run_dir"])}/report.html">{html.escape(row["run_dir"])}</a>'
        lines.append("<tr>" + "".join(cell(row[k]) for k in varied + ["status"] + METRICS) + f"<td>{link}</td></tr>")
    # Each metric against the first varied key, over the rows where it is a number.
    x = varied[0] if varied else "run"
    plots = []
    for metric in ("rms_body_acc", "rms_tire_load", "peak_body_disp"):
        points = sorted([number(r[x]) if varied else i, number(r[metric])] for i, r in enumerate(rows)
                        if number(r[metric]) is not None and (not varied or number(r[x]) is not None))
        plots.append({"label": metric, "points": points,
                      "log": bool(points) and min(p[1] for p in points) > 0})
    charts = "".join(f'<div><div class="caption">{html.escape(p["label"])} against {html.escape(x)}</div>'
                     f'<div id="chart{i}" class="chart"></div></div>' for i, p in enumerate(plots))
    body = (f"<h1>qcar sweep: {html.escape(os.path.basename(os.path.abspath(sweep_dir)))}</h1>"
            f"<p>{len(rows)} runs, varied: {html.escape(', '.join(varied) or 'nothing')}</p>"
            f'<div class="charts">{charts}</div><table id="runs"><tr>{header}</tr>{"".join(lines)}</table>')
    path = os.path.join(sweep_dir, "report.html")
    with open(path, "w") as f:
        f.write(page("qcar sweep " + sweep_dir, body, {"kind": "sweep", "x": x, "lines": plots}, "."))
    return [path] + written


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
    else:
        fail(f"{root}: no timeseries.csv or sweep.csv to report on (--html takes a run or a sweep)")
    for path in written:
        print(path)


if __name__ == "__main__":
    try:
        main()
    except (OSError, ValueError, KeyError, IndexError) as e:
        fail(f"{sys.argv[-1]}: cannot read what is there: {type(e).__name__}: {e}")
