#!/usr/bin/python3
"""qcar report: PNG figures from qcar output directories.

  qcar_report.py DIR

DIR may be:
  - a run (timeseries.csv): its time histories;
  - a sweep (sweep.csv): the metric against the first varied key, one line
    per combination of the others;
  - a `qcar paper` directory (cases/, fig9/, mismatch/, jitter/, step_road/,
    preview_horizon/, actuator_mismatch/): the paper's figures 2-9 plus the
    network-delay mismatch, jitter, step-road, preview-horizon and
    actuator-delay mismatch figures.
Figures are written into DIR; the names written are printed.
"""
import csv
import os
import sys
from collections import OrderedDict, defaultdict

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: E402
    import numpy as np  # noqa: E402
except ImportError as missing:  # not in deploy/install-deps.sh's paper set
    print(f"qcar report: error: the figures need Debian's python3-matplotlib and python3-numpy ({missing}); "
          "install them with: bash deploy/install-deps.sh test, or apt-get install python3-matplotlib",
          file=sys.stderr)
    sys.exit(1)

# Its sibling in the same directory (the source tree's studies/, or share/qcar/).
from qcar_report_data import abort_above, base_value, fail, read_sweep, read_timeseries, run_state, value  # noqa: E402

CASE_LABELS = OrderedDict([
    ("passive", "passive"),
    ("sfc-no-delay", "SFC, no delay"),
    ("sfc-35ms", "SFC, D = 35 ms"),
    ("dbc-35ms", "DBC, D = 35 ms"),
])

# Every paper figure is this size (960 x 540 px), so that they read alike in
# the README; tests/cli checks it.
FIGSIZE = (8, 4.5)
DPI = 120

# One colour per controller in every figure; SFC without delay is SFC's
# colour, dashed.
COLOURS = {
    "passive": "#7f7f7f",
    "sfc": "#1f77b4",
    "dbc": "#ff7f0e",
    "dbc-estimate": "#2ca02c",
    "dbc-estimate_raw": "#8c564b",
    "dbc-preview": "#d62728",
    "dbc-network": "#9467bd",
}
CASE_STYLES = {
    "passive": dict(color=COLOURS["passive"]),
    "sfc-no-delay": dict(color=COLOURS["sfc"], linestyle="--"),
    "sfc-35ms": dict(color=COLOURS["sfc"]),
    "dbc-35ms": dict(color=COLOURS["dbc"]),
}

# The metrics of sweep.csv, with their units.
METRIC_LABELS = {
    "rms_body_acc": "RMS body acceleration (m/s²)",
    "rms_body_acc_wk": "RMS body acceleration, ISO 2631-1 Wk (m/s²)",
    "peak_body_disp": "peak body displacement (m)",
    "peak_susp_travel": "peak suspension travel (m)",
    "rms_tire_load": "RMS dynamic tire load (N)",
}


def save(fig, out_dir, name, written):
    path = os.path.join(out_dir, name)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    written.append(path)


def stable_limits(series, margin=1.3):
    """Axis limits that fit the bounded curves; a diverging one leaves the axes."""
    peak = max(np.max(np.abs(s)) for s in series) if series else 1.0
    return -margin * peak, margin * peak


def plot_cases(case_dir, out_dir, written):
    cases = OrderedDict()
    missing = []  # drawn from no failed run: each figure says what is left out
    for name in CASE_LABELS:
        path = os.path.join(case_dir, name, "timeseries.csv")
        state = run_state(os.path.join(case_dir, name))
        if state is not None:
            missing.append(f"{CASE_LABELS[name]} ({state[:60]})")
        elif os.path.exists(path):
            cases[name] = read_timeseries(path)
    if not cases:
        fail(f"{case_dir}: no case completed, so there is nothing to draw: " + "; ".join(missing))
    missing_note = ("\nnot drawn, failed: " + "; ".join(missing)) if missing else ""
    any_case = next(iter(cases.values()))

    fig, ax = plt.subplots(figsize=FIGSIZE)
    ax.plot(any_case["t"], any_case["road_disp"] * 100, color="k")
    ax.set(xlabel="t (s)", ylabel="road height x0 (cm)", title="Fig. 2: road profile" + missing_note)
    save(fig, out_dir, "fig2_road.png", written)

    def overlay(names, column, scale, ylabel, title, filename):
        fig, ax = plt.subplots(figsize=FIGSIZE)
        bounded = []
        for name in names:
            if name not in cases:
                continue
            y = cases[name][column] * scale
            ax.plot(cases[name]["t"], y, label=CASE_LABELS[name], **CASE_STYLES[name])
            if name != "sfc-35ms":
                bounded.append(y)
        if bounded:
            ax.set_ylim(*stable_limits(bounded))
        note = " (SFC at 35 ms grows off the axes)" if "sfc-35ms" in names and "sfc-35ms" in cases else ""
        ax.set(xlabel="t (s)", ylabel=ylabel, title=title + note + missing_note)
        ax.legend(fontsize=8)
        save(fig, out_dir, filename, written)

    three = ["passive", "sfc-no-delay", "sfc-35ms"]
    four = three + ["dbc-35ms"]
    overlay(three, "body_disp", 100, "body displacement x2 (cm)", "Fig. 3: body displacement", "fig3_body_disp.png")
    overlay(four, "body_disp", 100, "body displacement x2 (cm)", "Fig. 4: with DBC", "fig4_body_disp_dbc.png")
    overlay(four, "body_acc", 1, "body acceleration (m/s²)", "Fig. 5: body acceleration", "fig5_body_acc.png")
    overlay(four, "tire_load", 1e-3, "dynamic tire load (kN)", "Fig. 7: dynamic tire load", "fig7_tire_load.png")
    overlay(four, "susp_travel", 100, "suspension travel x2 - x1 (cm)", "Fig. 8: suspension travel",
            "fig8_susp_travel.png")

    if "dbc-35ms" in cases:
        d = cases["dbc-35ms"]
        fig, ax = plt.subplots(figsize=FIGSIZE)
        ax.plot(d["t"], d["force_cmd"], color=COLOURS["dbc"], label="DBC: U(t), commanded")
        ax.plot(d["t"], d["force_applied"], "--", color="k", label="U(t - D), applied by the actuator")
        ax.set(xlabel="t (s)", ylabel="force (N)", title="Fig. 6: DBC control signal and its delayed application" + missing_note)
        ax.legend(fontsize=8)
        save(fig, out_dir, "fig6_control.png", written)


ROAD_LABELS = {
    "estimate": "road estimate",
    "estimate_raw": "raw road estimate (whole residual)",
    "preview": "road preview",
}


def controller_label(row, group_keys):
    """A legend entry a reader understands ("DBC, road preview"), and its colour."""
    kind = row.get("controller.type", "")
    road = row.get("controller.road", "ignore")
    compensate = row.get("controller.compensate", "none")
    parts, colour = [], None
    if kind:
        parts.append({"sfc": "SFC", "dbc": "DBC", "passive": "passive"}.get(kind, kind))
        colour = COLOURS.get(kind)
    if kind == "dbc" and road in ROAD_LABELS:
        parts.append(ROAD_LABELS[road])
        colour = COLOURS[f"dbc-{road}"]
    if kind == "dbc" and "controller.compensate" in group_keys:
        if compensate == "network":
            parts.append("modelling D + the measured network delay")  # its modelled delay varies by row
            colour = COLOURS["dbc-network"]
        else:
            parts.append(f"D modelled = {value(row, 'delay_modelled') * 1000:g} ms")
    for key in group_keys:
        if key not in ("controller.type", "controller.road", "controller.compensate"):
            parts.append(f"{key} = {row[key]}")
    return ", ".join(parts) or "runs", colour


def group_rows(rows, x_key, group_keys):
    groups = OrderedDict()
    for row in rows:
        label, colour = controller_label(row, group_keys)
        groups.setdefault((label, colour), []).append(row)
    for members in groups.values():
        members.sort(key=lambda r: float(r[x_key]))
    return groups


def plot_sweep(sweep_dir, out_dir, written, name, title, metric="rms_body_acc", x_scale=1000.0,
               x_label=None, log_y=True):
    rows, varied = read_sweep(os.path.join(sweep_dir, "sweep.csv"))
    x_key = varied[0]
    # Only results: a failed, interrupted or pending run has no metrics to draw.
    drawn = [r for r in rows if r["status"] in ("ok", "diverged")]
    left_out = len(rows) - len(drawn)
    if not drawn:
        fail(f"{sweep_dir}/sweep.csv: no run is done (ok or diverged), so there is nothing to draw")
    rows = drawn
    if left_out:
        title += f"\n{left_out} of {left_out + len(rows)} runs not drawn (failed, invalid, interrupted or pending)"
    group_keys = [k for k in varied[1:] if k != "controller.model_delay"]
    # What the base scenario fixes (sweep.json is read once per key, not per row).
    base = {key: base_value(sweep_dir, key) for key in ("controller.type", "controller.road") if key not in varied}
    base = {key: v for key, v in base.items() if v is not None}
    if not any(k.startswith("controller.") for k in group_keys):
        # One controller for the whole sweep: name it (and colour it) from the base scenario.
        for key, v in base.items():
            for r in rows:
                r[key] = v
            group_keys = [key] + group_keys if key == "controller.type" else group_keys + [key]
    elif "controller.type" in base:
        # Only the road term varies: the legend still names the controller.
        for r in rows:
            r["controller.type"] = base["controller.type"]
    groups = group_rows(rows, x_key, group_keys)
    fig, ax = plt.subplots(figsize=FIGSIZE)
    any_unstable = any_stopped = False
    for (label, colour), members in groups.items():
        x = np.array([value(r, x_key) for r in members]) * x_scale
        y = np.array([value(r, metric) for r in members])
        stable = np.array([r["stable"] == "true" for r in members])
        stopped = np.array([r["status"] == "diverged" for r in members])
        line, = ax.plot(x, y, marker=".", label=label, color=colour)
        ax.plot(x[~stable], y[~stable], "x", color=line.get_color(), markersize=7)
        # A run stopped at run.abort_above: its value covers the run until then, a floor of the true one.
        ax.plot(x[stopped], y[stopped], "o", markerfacecolor="none", color=line.get_color(), markersize=9)
        any_unstable |= bool(np.any(~stable))
        any_stopped |= bool(np.any(stopped))
    handles, labels = ax.get_legend_handles_labels()
    if any_unstable:
        handles.append(plt.Line2D([], [], linestyle="none", marker="x", color="k"))
        labels.append("linearly unstable (spectral radius ≥ 1)")
    if any_stopped:
        limit = abort_above(sweep_dir)
        handles.append(plt.Line2D([], [], linestyle="none", marker="o", markerfacecolor="none", color="k"))
        labels.append("run stopped when |x| passed run.abort_above" + (f" = {limit:g} m" if limit else "") +
                      ": value until then")
    ax.set(xlabel=x_label or f"{x_key} ({'ms' if x_scale == 1000.0 else ''})",
           ylabel=METRIC_LABELS.get(metric, metric.replace("_", " ")), title=title)
    if log_y:
        ax.set_yscale("log")
    ax.legend(handles, labels, fontsize=8)
    save(fig, out_dir, name, written)


def plot_jitter(sweep_dir, out_dir, written):
    rows, varied = read_sweep(os.path.join(sweep_dir, "sweep.csv"))
    rows = [r for r in rows if r["status"] in ("ok", "diverged")]
    if not rows:
        fail(f"{sweep_dir}/sweep.csv: no run is done, so there is nothing to draw")
    level_key = next(k for k in varied if k.endswith("jitter_mean"))
    by_level = defaultdict(list)
    for r in rows:
        by_level[value(r, level_key)].append(value(r, "rms_body_acc"))
    levels = sorted(by_level)
    fig, ax = plt.subplots(figsize=FIGSIZE)
    ax.boxplot([by_level[l] for l in levels], labels=[f"{l * 1000:g}" for l in levels],
               boxprops=dict(color=COLOURS["dbc"]), medianprops=dict(color="k"))
    ax.set(xlabel="mean exponential jitter on the command link (ms)", ylabel=METRIC_LABELS["rms_body_acc"],
           title=f"DBC under jitter: distribution over {len(by_level[levels[0]])} seeds per level")
    save(fig, out_dir, "jitter.png", written)


def plot_step_road(sweep_dir, out_dir, written):
    """Body displacement on the step road, one curve per run of the sweep."""
    rows, varied = read_sweep(os.path.join(sweep_dir, "sweep.csv"))
    fig, ax = plt.subplots(figsize=FIGSIZE)
    left_out = 0
    t = None
    for r in rows:
        run_dir = os.path.join(sweep_dir, r["run_dir"])
        if r["status"] not in ("ok", "diverged") or not os.path.exists(os.path.join(run_dir, "timeseries.csv")):
            left_out += 1
            continue
        d = read_timeseries(os.path.join(run_dir, "timeseries.csv"))
        t = d["t"]
        type_, delay, road = r["controller.type"], value(r, "actuator.delay"), r["controller.road"]
        name, colour = controller_label(r, ["controller.type", "controller.road"])
        label = name if type_ == "passive" else f"{name}, D = {delay * 1000:g} ms"  # passive applies no force
        # SFC without delay: SFC's colour, dashed, as in Figs. 3-8.
        style = "--" if type_ == "sfc" and delay == 0 else "-"
        ax.plot(d["t"], d["body_disp"], style, color=colour, label=label)
    if t is None:
        fail(f"{sweep_dir}/sweep.csv: no run is done (ok or diverged), so there is nothing to draw")
    else:
        road = read_timeseries(os.path.join(sweep_dir, rows[0]["run_dir"], "timeseries.csv"))
        ax.plot(road["t"], road["road_disp"], "k:", label="road")
    title = "0.05 m step road: body displacement"
    if left_out:
        title += f"\n{left_out} of {len(rows)} runs not drawn (failed, invalid, interrupted or pending)"
    ax.set(xlabel="t (s)", ylabel="body displacement x2 (m)", title=title)
    ax.legend(fontsize=8)
    save(fig, out_dir, "step_road.png", written)


def plot_run(run_dir, out_dir, written):
    d = read_timeseries(os.path.join(run_dir, "timeseries.csv"))
    state = run_state(run_dir)
    panels = [("road_disp", "road (m)"), ("body_disp", "body x2 (m)"), ("body_acc", "body acc (m/s²)"),
              ("force_cmd", "force (N)"), ("tire_load", "tire load (N)"), ("susp_travel", "susp travel (m)")]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 10), sharex=True)
    for ax, (column, label) in zip(axes, panels):
        ax.plot(d["t"], d[column])
        if column == "force_cmd":
            ax.plot(d["t"], d["force_applied"], "--", label="applied")
            ax.legend(fontsize=7)
        ax.set_ylabel(label, fontsize=8)
    axes[-1].set_xlabel("t (s)")
    if state is not None:
        axes[0].set_title(f"incomplete run, {len(d)} rows: {state[:90]}", fontsize=8, color="darkred")
    save(fig, out_dir, "run.png", written)


def main():
    if len(sys.argv) != 2:
        fail("usage: qcar report DIR")
    root = sys.argv[1]
    if not os.path.isdir(root):
        fail(f"{root}: not a directory")
    written = []
    if os.path.isdir(os.path.join(root, "cases")):
        plot_cases(os.path.join(root, "cases"), root, written)
        if os.path.exists(os.path.join(root, "fig9", "sweep.csv")):
            plot_sweep(os.path.join(root, "fig9"), root, written, "fig9_rms_vs_delay.png",
                       "Fig. 9: RMS body acceleration against delay D", x_label="D (ms)")
        if os.path.exists(os.path.join(root, "mismatch", "sweep.csv")):
            plot_sweep(os.path.join(root, "mismatch"), root, written, "mismatch.png",
                       "Injected network delay vs D = 35 ms",
                       x_label="injected command-link delay (ms)")
        if os.path.exists(os.path.join(root, "jitter", "sweep.csv")):
            plot_jitter(os.path.join(root, "jitter"), root, written)
        if os.path.exists(os.path.join(root, "step_road", "sweep.csv")):
            plot_step_road(os.path.join(root, "step_road"), root, written)
        if os.path.exists(os.path.join(root, "actuator_mismatch", "sweep.csv")):
            plot_sweep(os.path.join(root, "actuator_mismatch"), root, written, "actuator_mismatch.png",
                       "Actual actuator delay vs the modelled D = 35 ms",
                       x_label="actual actuator delay (ms)")
        if os.path.exists(os.path.join(root, "preview_horizon", "sweep.csv")):
            plot_sweep(os.path.join(root, "preview_horizon"), root, written, "preview_horizon.png",
                       "Road preview (D = 35 ms): RMS body acc. against P",
                       x_label="preview horizon P (ms)", log_y=False)
    elif os.path.exists(os.path.join(root, "sweep.csv")):
        plot_sweep(root, root, written, "sweep.png", "sweep")
    elif os.path.exists(os.path.join(root, "timeseries.csv")):
        plot_run(root, root, written)
    elif any(os.path.exists(os.path.join(root, c, "timeseries.csv")) for c in CASE_LABELS):
        plot_cases(root, root, written)
    else:
        fail(f"{root}: no timeseries.csv, sweep.csv or cases/ to report on")
    for path in written:
        print(path)


if __name__ == "__main__":
    try:
        main()
    except (OSError, ValueError, KeyError, IndexError, csv.Error) as e:
        fail(f"{sys.argv[-1]}: cannot read what is there: {type(e).__name__}: {e}")
