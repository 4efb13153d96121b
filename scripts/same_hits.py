#!/usr/bin/env python3
"""Whether two kinetrace binaries trace the same frames: hits, sum of t and occluded shadow
rays of every frame, bit for bit, on every protocol scene, with each structure and with packets
and single rays. For refactors that must change no result.

    python3 scripts/same_hits.py OLD_BINARY NEW_BINARY [--scenes bunny,...] [--frames 0..3]
        [--size 1024] [--accels bvh,grid,kdtree] [--traces auto,single]

Prints one line per configuration and exits 1 if any frame differs.
"""
import argparse, json, os, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "..", "shared", "bench", "scenes")
ALL = "bunny,dragon,fox,robot,marbles,explode,toys,forest"


def frames(binary, scene, accel, trace, a):
    cmd = [binary, "bench", os.path.join(SCENES, scene + ".glb"), "--json", "--no-warmup",
           "--frames", a.frames, "--size", a.size, "--accel", accel, "--trace", trace]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    rows = [json.loads(l) for l in out.splitlines() if l.startswith("{")]
    return [(r["frame"], r["hits"], r["sum_t"], r["occluded"]) for r in rows if not r.get("summary")]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--scenes", default=ALL)
    ap.add_argument("--frames", default="0..3")
    ap.add_argument("--size", default="1024")
    ap.add_argument("--accels", default="bvh,grid,kdtree")
    ap.add_argument("--traces", default="auto,single")
    a = ap.parse_args()
    bad = 0
    for scene in a.scenes.split(","):
        for accel in a.accels.split(","):
            for trace in a.traces.split(","):
                old = frames(a.old, scene, accel, trace, a)
                new = frames(a.new, scene, accel, trace, a)
                same = old == new and len(old) > 0
                bad += not same
                hits = sum(f[1] for f in new)
                occl = sum(f[3] for f in new)
                print(f"{'same' if same else 'DIFFERENT':9} {scene:8} {accel:6} {trace:6} "
                      f"frames {len(new)} hits {hits} occluded {occl}", flush=True)
                if not same:
                    print(f"  old {old}\n  new {new}", flush=True)
    print(f"{bad} configuration(s) differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
