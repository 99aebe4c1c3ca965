#!/usr/bin/env python3
"""Fails when the product's folders include each other in a circle, or when a
folder includes one it may not (docs/architecture.md, "Folders").

Reads every `#include "folder/..."` line of the C and C++ sources under the
top-level folders (tests/ and build trees left out): an include of another
top-level folder is an arrow from the including file's folder to it.

    tests/check_folder_dependencies.py [REPO]      # exit 0: one way only
"""
import pathlib
import re
import sys

SOURCES = {".c", ".h", ".cpp", ".hpp", ".cc", ".hh", ".in"}
SKIPPED = {"tests", "docs", "scenarios", ".git", ".ci"}
INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"/]+)/[^"]+"', re.M)
# What a folder may include, beyond itself; folders not named here may
# include anything that keeps the graph free of circles.
ALLOWED = {
    "common": set(),
    "idl": set(),
    "dds": {"common"},
    "link": {"dds", "common"},
    "participant": {"dds", "common"},
}
# What a folder must never include. The DDS-free jobs stay DDS-free, and
# nothing builds on the command line.
# A component's folder holds its DDS-free library and its node's main,
# which alone includes libqcar-participant's public header (<qcar/...>).
DDS = {"dds", "orchestrator", "idl"}
RUNS = {"orchestrator", "engine", "results", "analysis", "studies"}
# The loop and both transports name no component: they perform the stages
# of the run's graph (common/run_graph.cpp), and the in-process transport
# calls the components through the list engine/CMakeLists.txt generates.
COMPONENTS = {"plant", "actuator", "controller"}
FORBIDDEN = {
    "plant": RUNS,
    "actuator": RUNS,
    "controller": RUNS,
    "engine": DDS | {"results", "analysis", "studies"} | COMPONENTS,
    "orchestrator": COMPONENTS,
    "analysis": DDS | {"results", "studies"},
    "results": DDS | {"studies"},
    "studies": DDS,
}
EVERYONE_FORBIDDEN = {"cli"}


def arrows(repo):
    top = {p.name for p in repo.iterdir() if p.is_dir() and not p.name.startswith(".")}
    found = {}  # (from, to) -> first "file:line" that makes it
    for folder in sorted(top - SKIPPED):
        if folder.startswith("build"):
            continue
        for path in sorted((repo / folder).rglob("*")):
            if path.suffix not in SOURCES or not path.is_file():
                continue
            text = path.read_text(errors="replace")
            for m in INCLUDE.finditer(text):
                target = m.group(1)
                if target in top and target != folder:
                    line = text.count("\n", 0, m.start()) + 1
                    found.setdefault((folder, target), f"{path.relative_to(repo)}:{line}")
    return found


def cycles(edges):
    """Every elementary circle's folders, found by depth-first search."""
    graph = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
    seen = set()
    result = []

    def walk(start, node, path):
        for nxt in sorted(graph.get(node, ())):
            if nxt == start:
                circle = path + [start]
                key = frozenset(circle)
                if key not in seen:
                    seen.add(key)
                    result.append(circle)
            elif nxt not in path and nxt > start:
                walk(start, nxt, path + [nxt])

    for start in sorted(graph):
        walk(start, start, [start])
    return result


def main():
    repo = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[1])
    edges = arrows(repo)
    problems = []
    for circle in cycles(edges):
        hops = [f"{a} -> {b} ({edges[(a, b)]})" for a, b in zip(circle, circle[1:])]
        problems.append("folders include each other in a circle: " + "; ".join(hops))
    for (a, b), where in sorted(edges.items()):
        if a in ALLOWED and b not in ALLOWED[a]:
            allowed = ", ".join(sorted(ALLOWED[a])) or "no other folder"
            problems.append(f"{a}/ includes {b}/ ({where}); it may include only {allowed}")
        if b in FORBIDDEN.get(a, set()) or b in EVERYONE_FORBIDDEN:
            problems.append(f"{a}/ includes {b}/ ({where}), which it must not")
    for p in problems:
        print("error: " + p)
    if problems:
        return 1
    by_folder = {}
    for a, b in edges:
        by_folder.setdefault(a, []).append(b)
    for a in sorted(by_folder):
        print(f"{a}/ -> " + ", ".join(f"{b}/" for b in sorted(by_folder[a])))
    print(f"{len(edges)} arrows between folders, no circle")
    return 0


if __name__ == "__main__":
    sys.exit(main())
