#!/usr/bin/env python3
"""Two (or more) kinetrace binaries' shading time on the protocol's scenes, in alternating
runs (A, B, A, B, ...) so that a machine whose load drifts treats them alike: per scene and
binary, the minimum and median over the runs of `kinetrace bench SCENE --json`'s median
shade_ms, the flat column's minimum, the traced part's minimum, and the median of each run's
shading / traced (a ratio of two times from one run, steadier under a drifting load).

    python3 scripts/ab_shading.py --scenes fox,bunny target/base/kinetrace-OLD target/release/kinetrace

Used for the before/after pairs of docs/bench-log.md's shading entries.
"""
import argparse, json, os, subprocess, sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_vs_embree import SCENES


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("binaries", nargs="+")
    ap.add_argument("--scenes", default="fox,bunny,forest,marbles")
    ap.add_argument("--runs", type=int, default=5)
    a = ap.parse_args()
    for scene in a.scenes.split(","):
        path = os.path.join(SCENES, scene + ".glb")
        runs = {b: [] for b in a.binaries}
        for _ in range(a.runs):
            for b in a.binaries:
                out = subprocess.run([b, "bench", path, "--json"], capture_output=True, text=True, check=True)
                d = json.loads(out.stdout.strip().splitlines()[-1])
                runs[b].append((d["shade_ms"], d["raycast_shade_ms"], d["total_ms"], d["shade_ms"] / d["total_ms"]))
        for b, v in runs.items():
            v.sort()
            print(f"{scene:8s} {os.path.basename(b):24s} shade min {v[0][0]:.2f} median {v[len(v) // 2][0]:.2f}"
                  f"  flat min {min(x[1] for x in v):.2f}  traced min {min(x[2] for x in v):.2f}"
                  f"  shading/traced median {sorted(x[3] for x in v)[len(v) // 2]:.3f}")


if __name__ == "__main__":
    sys.exit(main())
