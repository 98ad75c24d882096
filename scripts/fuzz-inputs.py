#!/usr/bin/env python3
"""Mutation fuzzing of the shipped input files, through the commands that read them.

Each input is a shipped sweep, refine or scene file with one mutation: up to three numbers set
to extremes (0, -1, 1e300, 4294967296, nan, ...), a line deleted or moved, or the file cut
short. It goes through `sweep plan --dry-run` (sweep files), `sweep refine --dry-run` (refine
files) or `sweep simulate --t-end` (scene files), under a time limit. A bad outcome is an exit
code other than 0 or 1, a panic, an allocation failure, or a run past the limit; each is
written to OUT/bad-N.toml with the file it came from.

    cargo build --release
    scripts/fuzz-inputs.py --inputs 100000 --seed 1 --out /tmp/fuzz

Nothing else is written: a mutated file lives beside its original (relative `scene = ...`
references must resolve) under a name starting with `.fuzz-`, and is removed after its run.
"""
import argparse
import glob
import os
import random
import re
import subprocess
import sys
import time

EXTREMES = ["0", "-1", "1e300", "-1e300", "1e-300", "4294967296", "18446744073709551615",
            "1e8", "1e6", "nan", "inf", "-inf", "0.5", "2", "1e20", "-0.0", "9999999999", "3"]
NUMBER = re.compile(r"(?<![A-Za-z_])-?\d+(\.\d+)?([eE][-+]?\d+)?")


def mutate(text, rng):
    lines = text.split("\n")
    op = rng.random()
    if op < 0.6:
        for _ in range(rng.randint(1, 3)):
            found = list(NUMBER.finditer(text))
            if not found:
                break
            m = rng.choice(found)
            text = text[: m.start()] + rng.choice(EXTREMES) + text[m.end():]
        return text
    if op < 0.8:
        del lines[rng.randrange(len(lines))]
    elif op < 0.9:
        lines.insert(rng.randrange(len(lines)), lines.pop(rng.randrange(len(lines))))
    else:
        return text[: rng.randrange(len(text))]
    return "\n".join(lines)


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--inputs", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds per input")
    ap.add_argument("--out", default="fuzz-out")
    ap.add_argument("--sweep", default=os.path.join(root, "target/release/sweep"))
    a = ap.parse_args()
    rng = random.Random(a.seed)
    os.makedirs(a.out, exist_ok=True)
    db = os.path.join(a.out, "refine.db")
    files = sorted(glob.glob(os.path.join(root, "sweeps/**/*.toml"), recursive=True))
    bad, start = 0, time.time()
    for _ in range(a.inputs):
        src = rng.choice(files)
        text = mutate(open(src).read(), rng)
        path = os.path.join(os.path.dirname(src), ".fuzz-%d.toml" % os.getpid())
        with open(path, "w") as f:
            f.write(text)
        if "/refine/" in src:
            cmd = [a.sweep, "refine", path, "--dry-run", "--db", db]
        elif "/scenes/" in src:
            cmd = [a.sweep, "simulate", path, "--t-end", "0.001"]
        else:
            cmd = [a.sweep, "plan", "--dry-run", path]
        try:
            r = subprocess.run(cmd, capture_output=True, timeout=a.timeout)
            err = r.stderr.decode(errors="replace")
            why = None
            if r.returncode not in (0, 1):
                why = "exit %d" % r.returncode
            elif "panicked" in err or "memory allocation" in err:
                why = "panic or abort"
        except subprocess.TimeoutExpired:
            why, err = "past %g s" % a.timeout, ""
        finally:
            os.remove(path)
        if why:
            with open(os.path.join(a.out, "bad-%d.toml" % bad), "w") as f:
                f.write("# from %s: %s\n# %s\n%s" % (os.path.relpath(src, root), why,
                                                     err.strip().split("\n")[-1][:200], text))
            bad += 1
    print("%d inputs, %d bad, %.0f s" % (a.inputs, bad, time.time() - start))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
