"""Run the benchmarks and write what each printed into docs/performance.md, beside the command that printed it.

Every figure in docs/performance.md is a benchmark's own output, copied verbatim under its command, with the
date, the commit, the build (mypyc-compiled or pure models) and the machine's load average before and after the
run: a figure is never typed by hand, and one taken on a loaded machine says so. ``make bench`` runs them all;
``python bench/report.py bench_master bench_realtime`` reruns those and keeps the other sections as they were;
``--args`` gives the one benchmark named other arguments than ``make bench``'s (a shorter run), and its section
shows them.

Usage: ``python bench/report.py [NAME ...] [--args "ARGS"] [--list]``
"""

from __future__ import annotations

import argparse
import datetime
import os
import re
import shlex
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from builds import installed_build

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "performance.md"

BENCHES: dict[str, list[str]] = {
    "bench_models": [],
    "bench_fmus": [],
    "bench_native": [],
    "bench_portable": [],
    "bench_master": ["--repeat", "3"],
    "bench_realtime": ["--conditions", "quiet", "--soak", "0"],
    "bench_realtime_loaded": ["--conditions", "loaded", "--soak", "0"],
    "bench_realtime_soak": ["--conditions", "none", "--soak", "600"],
    "bench_startup": [],
    "bench_drive": [],
    "bench_loopback": [],
    "bench_view": [],
    "bench_sweep": [],
}
"""Each benchmark and the arguments ``make bench`` gives it (its defaults otherwise)."""

SCRIPTS = {"bench_realtime_loaded": "bench_realtime", "bench_realtime_soak": "bench_realtime"}
"""Sections that are another script's run: bench_realtime's quiet rows, loaded rows and 10-minute soak apart (each
takes 10-20 minutes)."""

HEADER = """# Performance

Every figure on this page is the output of the command above it, copied by `bench/report.py` (`make bench`
reruns them all; `python bench/report.py NAME` reruns one). Each section says when it ran, on which commit and
build, and the machine's load average (1 minute) before and after: on this 2-core machine other jobs may run, and
a loaded figure moves by tens of per cent from one run to the next. Medians, run counts and what is compared are
in each benchmark's own output.
"""

SECTION = re.compile(r"^<!-- bench:(?P<name>\w+) -->$.*?^<!-- /bench -->$", re.M | re.S)


def load_average() -> str:
    return f"{os.getloadavg()[0]:.1f}"


def commit() -> str:
    out = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=ROOT, capture_output=True, text=True)
    return out.stdout.strip() or "unknown"


def run(name: str, arguments: Sequence[str] | None = None) -> str:
    """Run one benchmark (``make bench``'s arguments, or these): its section, its output verbatim or its failure."""
    command = [sys.executable, f"bench/{SCRIPTS.get(name, name)}.py",
               *(BENCHES[name] if arguments is None else arguments)]
    shown = " ".join(["python", *command[1:]])
    before, started = load_average(), datetime.datetime.now(datetime.timezone.utc)
    print(f"report: {shown}", file=sys.stderr, flush=True)
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    after = load_average()
    status = "" if done.returncode == 0 else f"; **exit code {done.returncode}**, its stderr below its output"
    text = done.stdout.rstrip() + ("\n" + done.stderr.rstrip() if done.returncode else "")
    return (f"<!-- bench:{name} -->\n## {name}\n\n`{shown}`\n\n"
            f"{started:%Y-%m-%d %H:%M} UTC, commit {commit()}, {installed_build()} build, "
            f"load average {before} before, {after} after{status}\n\n```\n{text}\n```\n<!-- /bench -->")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", metavar="NAME", help="benchmarks to rerun (default: all)")
    parser.add_argument("--args", help="the arguments of the one benchmark named (default: make bench's)")
    parser.add_argument("--list", action="store_true", help="list the benchmarks and exit")
    args = parser.parse_args()
    if args.args is not None and len(args.names) != 1:
        parser.error("--args needs exactly one benchmark named")
    if args.list:
        print("\n".join(BENCHES))
        return 0
    unknown = sorted(set(args.names) - set(BENCHES))
    if unknown:
        parser.error(f"no benchmark {', '.join(unknown)}; known: {', '.join(BENCHES)}")
    kept = {m["name"]: m.group(0) for m in SECTION.finditer(PAGE.read_text(encoding="utf-8"))} if PAGE.exists() else {}
    sections = dict(kept)
    for name in args.names or list(BENCHES):
        sections[name] = run(name, None if args.args is None else shlex.split(args.args))
        PAGE.write_text(render(sections), encoding="utf-8")  # after each: a long run interrupted keeps the rest
    return 0


def render(sections: dict[str, str]) -> str:
    missing = [name for name in BENCHES if name not in sections]
    note = f"\nNot run yet: {', '.join(missing)}.\n" if missing else ""
    return HEADER + note + "\n" + "\n\n".join(sections[n] for n in BENCHES if n in sections) + "\n"


if __name__ == "__main__":
    sys.exit(main())
