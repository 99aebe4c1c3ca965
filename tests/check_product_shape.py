#!/usr/bin/env python3
"""Fails when the product's shape breaks #19's two size rules (docs/architecture.md):
no file over 450 lines, and no top-level folder over a quarter of the lines.

Counts every line of the C, C++ and Python files outside tests/, examples/,
bench/, docs/, deploy/, scenarios/ and build trees, as #19 measured them.

    tests/check_product_shape.py [REPO]      # exit 0: both rules hold
"""
import pathlib
import sys

SOURCES = {".c", ".h", ".cpp", ".hpp", ".cc", ".hh", ".py"}
NOT_PRODUCT = {"tests", "examples", "bench", "docs", "deploy", "scenarios"}
MAX_FILE_LINES = 450
MAX_FOLDER_SHARE = 0.25


def product_files(repo):
    for folder in sorted(p for p in repo.iterdir() if p.is_dir()):
        name = folder.name
        if name.startswith(".") or name.startswith("build") or name in NOT_PRODUCT:
            continue
        for path in sorted(folder.rglob("*")):
            if path.suffix in SOURCES and path.is_file():
                yield name, path


def main():
    repo = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[1])
    lines_by_folder = {}
    longest = []
    problems = []
    for folder, path in product_files(repo):
        lines = len(path.read_text(errors="replace").splitlines())
        lines_by_folder[folder] = lines_by_folder.get(folder, 0) + lines
        longest.append((lines, str(path.relative_to(repo))))
        if lines > MAX_FILE_LINES:
            problems.append(f"{path.relative_to(repo)} has {lines} lines, over {MAX_FILE_LINES}")
    total = sum(lines_by_folder.values())
    if total == 0:
        print("error: no product source found under " + str(repo))
        return 1
    for folder, lines in sorted(lines_by_folder.items()):
        if lines > MAX_FOLDER_SHARE * total:
            problems.append(f"{folder}/ holds {lines} of {total} lines ({100 * lines / total:.1f} %), over a quarter")
    for p in problems:
        print("error: " + p)
    if problems:
        return 1
    largest = max(lines_by_folder.items(), key=lambda item: item[1])
    longest.sort(reverse=True)
    print(f"{total} lines; the largest folder {largest[0]}/ {100 * largest[1] / total:.1f} %; the longest files: " +
          ", ".join(f"{name} {lines}" for lines, name in longest[:3]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
