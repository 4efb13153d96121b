#!/usr/bin/env python3
"""Instructions one frame costs (load and build included), counted by cachegrind, for one or
more kinetrace binaries side by side: the check that a refactor of hot code left its machine
code alone. One thread, one frame, no warm-up, the packet kernels' copy for `--simd`.

    python3 scripts/instructions.py BINARY [BINARY ...] [--scenes bunny,forest,toys]
        [--accels bvh,grid,kdtree] [--simd avx2] [--size 1024]

Needs valgrind. Prints a markdown table, millions of instructions per binary.
"""
import argparse, os, re, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "..", "shared", "bench", "scenes")


def count(binary, scene, accel, a):
    cmd = ["valgrind", "--tool=cachegrind", "--cache-sim=no", "--cachegrind-out-file=/dev/null",
           binary, "bench", os.path.join(SCENES, scene + ".glb"), "--frames", "1", "--no-warmup",
           "--threads", "1", "--simd", a.simd, "--size", a.size, "--accel", accel]
    err = subprocess.run(cmd, check=True, capture_output=True, text=True).stderr
    m = re.search(r"I\s+refs:\s+([\d,]+)", err)
    if not m:
        sys.exit(f"no instruction count from cachegrind for {binary} on {scene}:\n{err[-2000:]}")
    return int(m.group(1).replace(",", "")) / 1e6


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("binaries", nargs="+")
    ap.add_argument("--scenes", default="bunny,forest,toys")
    ap.add_argument("--accels", default="bvh,grid,kdtree")
    ap.add_argument("--simd", default="avx2")
    ap.add_argument("--size", default="1024")
    a = ap.parse_args()
    names = [os.path.basename(b) for b in a.binaries]
    print("| scene | accel | " + " | ".join(f"{n} M instr" for n in names) + " |")
    print("| --- | --- |" + " ---: |" * len(names))
    for scene in a.scenes.split(","):
        for accel in a.accels.split(","):
            row = [count(b, scene, accel, a) for b in a.binaries]
            print(f"| {scene} | {accel} | " + " | ".join(f"{x:.1f}" for x in row) + " |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
