"""Reading qcar's output directories for qcar_report.py: a run's
timeseries.csv and summary.json, a sweep's sweep.csv and the base scenario
in its sweep.json. What is torn or edited is refused, naming the file and
line (exit code 2).
"""
import csv
import json
import os
import re
import sys

import numpy as np


def fail(message):
    print(f"qcar report: error: {message}", file=sys.stderr)
    sys.exit(2)


class Unreadable(ValueError):
    """A torn or edited file; the message names it (and the line where known)."""


def load_timeseries(path):
    """The rows of a timeseries.csv; Unreadable when it is torn, edited or empty."""
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        if f.tell() > 0:
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                raise Unreadable(f"{path}: not a complete qcar timeseries (its last line is cut short: a torn write)")
    try:
        data = np.genfromtxt(path, delimiter=",", names=True, invalid_raise=True)
    except ValueError as e:
        # e.g. a line torn by a full disk: name the first bad line, not a traceback.
        first = str(e).strip().splitlines()
        raise Unreadable(f"{path}: not a complete qcar timeseries ({first[-1].strip() if first else e})") from None
    if data.size == 0 or data.dtype.names is None or "t" not in data.dtype.names:
        raise Unreadable(f"{path}: no rows")
    data = np.atleast_1d(data)
    if not np.all(np.isfinite(data["t"])):
        raise Unreadable(f"{path}: not a complete qcar timeseries (a row has no time)")
    return data


def read_timeseries(path):
    """load_timeseries, ending the report (exit code 2) on a torn or edited file."""
    try:
        return load_timeseries(path)
    except Unreadable as e:
        fail(str(e))


def run_state(run_dir):
    """None when the run in run_dir completed; else why not (from its summary.json)."""
    try:
        with open(os.path.join(run_dir, "summary.json")) as f:
            summary = json.load(f)
    except (OSError, ValueError):
        return "no readable summary.json"
    if summary.get("complete"):
        return None
    return (summary.get("error") or "incomplete").splitlines()[0]


# The columns of sweep.csv after the varied keys (studies/sweep.cpp, kResultColumns).
RESULT_COLUMNS = (
    "status,diverged,diverged_at,rms_body_acc,rms_body_acc_wk,peak_body_disp,peak_susp_travel,rms_tire_load,stable,"
    "spectral_radius,delay_modelled,delay_actuator,delay_sensor_mean,delay_command_mean,lost_sensor,"
    "lost_command,delay_effective_mean,delay_mismatch,run_dir").split(",")


def read_sweep(path):
    """The rows of a sweep.csv as qcar wrote it whole; a torn or edited one is refused, naming its line."""
    with open(path, newline="") as f:
        text = f.read()
    if text and not text.endswith("\n"):
        fail(f"{path}: not a complete qcar sweep.csv (its last line is cut short: a torn write)")
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if not header:
        fail(f"{path}: no rows")
    if "status" not in header:
        fail(f"{path}: not a qcar sweep.csv (no status column)")
    varied = header[: header.index("status")]
    if header[len(varied):] != RESULT_COLUMNS:
        fail(f"{path}:1: not a qcar sweep.csv header (expected the varied keys, then {','.join(RESULT_COLUMNS)})")
    rows, seen = [], set()
    for line, fields in enumerate(reader, start=2):
        if len(fields) != len(header):
            fail(f"{path}:{line}: has {len(fields)} fields, expected {len(header)} (a torn or edited file)")
        row = dict(zip(header, fields))
        run_dir = row["run_dir"]
        if not re.fullmatch(r"runs/[0-9]{4,}", run_dir) or run_dir in seen:
            fail(f"{path}:{line}: run_dir '{run_dir}' is not a run of this sweep (a torn or edited file)")
        seen.add(run_dir)
        rows.append(row)
    if not rows:
        fail(f"{path}: no rows")
    return rows, varied


def base_value(sweep_dir, key):
    """KEY ("run.abort_above") of the sweep's base scenario, as text without quotes, or None."""
    try:
        with open(os.path.join(sweep_dir, "sweep.json")) as f:
            toml = json.load(f).get("base_scenario_toml", "")
    except (OSError, ValueError):
        return None
    wanted_section, name = key.rsplit(".", 1)
    section = ""
    for line in toml.splitlines():
        line = line.strip()
        if line.startswith("["):
            section = line.strip("[]")
        elif section == wanted_section and line.split("=", 1)[0].strip() == name:
            return line.split("=", 1)[1].strip().strip('"')
    return None


def abort_above(sweep_dir):
    """run.abort_above of the sweep's base scenario (m), or None."""
    try:
        return float(base_value(sweep_dir, "run.abort_above"))
    except (TypeError, ValueError):
        return None


def value(row, key):
    try:
        return float(row[key])
    except (ValueError, KeyError):
        return float("nan")
