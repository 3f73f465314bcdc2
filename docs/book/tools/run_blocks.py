#!/usr/bin/env python3
"""Run the book's code blocks that are tagged to run: a fenced block whose info string is
`sh,ci` (or `bash,ci`) runs in bash with `set -euo pipefail`, one tagged `python,ci` in the
Python given with --python. Each block runs in a fresh temporary folder that holds links to the
repository's `scenarios/`, `sweeps/`, `benchmarks/` and `bases/`, with the built `armlab` first
on PATH, so that whatever a block writes lands there and never in the tree. A shell line written
`! command` must fail (exit non-zero); every other line must succeed.

    python3 docs/book/tools/run_blocks.py --armlab target/release/armlab [--python PYTHON]

Without --python the Python blocks are listed as not run, and the script fails if any exist,
unless --shell-only is given (for a machine without the Python package).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
BOOK = ROOT / "docs" / "book" / "src"
INPUTS = ("scenarios", "sweeps", "benchmarks", "bases")
FENCE = re.compile(r"^(```+)(.*)$")


def blocks(path: Path):
    """(line, language, code) of every block of `path` tagged to run."""
    lines = path.read_text().splitlines()
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, info = m.group(1), m.group(2).strip()
        start = i
        i += 1
        body = []
        while i < len(lines) and not lines[i].startswith(fence):
            body.append(lines[i])
            i += 1
        i += 1
        tags = [t.strip() for t in info.split(",")]
        if "ci" in tags[1:]:
            yield start + 1, tags[0], "\n".join(body) + "\n"


def shell(code: str) -> str:
    """The block as a bash script: each `! command` line must fail."""
    out = ["set -euo pipefail"]
    for line in code.splitlines():
        if line.startswith("! "):
            cmd = line[2:]
            shown = cmd.replace("'", "'\\''")
            out += ["if (", cmd, f"); then echo 'expected to fail, but succeeded: {shown}' >&2; exit 1; fi"]
        else:
            out.append(line)
    return "\n".join(out) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--armlab", required=True, help="the built armlab binary")
    ap.add_argument("--python", help="the Python (with armlab installed) for python,ci blocks")
    ap.add_argument("--shell-only", action="store_true", help="run the shell blocks alone")
    args = ap.parse_args()
    armlab = Path(args.armlab).resolve()
    if not armlab.is_file():
        print(f"no armlab binary at {armlab}", file=sys.stderr)
        return 2
    env = dict(os.environ, PATH=f"{armlab.parent}{os.pathsep}{os.environ.get('PATH', '')}")
    env.pop("MPLBACKEND", None)
    env["MPLBACKEND"] = "Agg"
    passed, failed, skipped = 0, [], []
    for md in sorted(BOOK.rglob("*.md")):
        for line, lang, code in blocks(md):
            where = f"{md.relative_to(ROOT)}:{line}"
            if lang in ("sh", "bash"):
                cmd = ["bash", "-c", shell(code)]
            elif lang == "python":
                if not args.python:
                    skipped.append(where)
                    continue
                cmd = [args.python, "-c", code]
            else:
                failed.append(f"{where}: no runner for a `{lang},ci` block")
                continue
            with tempfile.TemporaryDirectory(prefix="armlab-book-") as d:
                for name in INPUTS:
                    os.symlink(ROOT / name, Path(d) / name)
                r = subprocess.run(cmd, cwd=d, env=env, capture_output=True, text=True, stdin=subprocess.DEVNULL)
            if r.returncode == 0:
                passed += 1
                print(f"ok   {where} ({lang})")
            else:
                failed.append(where)
                print(f"FAIL {where} ({lang}), exit {r.returncode}\n--- stdout\n{r.stdout}--- stderr\n{r.stderr}")
    for s in skipped:
        print(f"not run (no --python): {s}")
    if skipped and not args.shell_only:
        failed.append(f"{len(skipped)} python block(s) not run: pass --python, or --shell-only")
    for f in failed:
        print(f"failed: {f}", file=sys.stderr)
    print(f"{passed} passed, {len(failed)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
