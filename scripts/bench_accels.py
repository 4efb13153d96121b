#!/usr/bin/env python3
"""Issue 5's measurement: the structures side by side on every protocol scene, in one run, the
tracers taking turns scene by scene: build (or per-frame update) ms, primary Mrays/s, and
ray-triangle tests per primary ray, for the single-ray grid (3D-DDA), coherent grid traversal,
the kd-tree (single rays and packets), the BVH (single rays and packets), and Embree (single
and packet16).

    python3 scripts/bench_accels.py [--scenes bunny,...] [--out rows.jsonl] [--counters]

`--counters` adds the grid's ray-triangle tests per primary ray with mailboxing and frustum
culling off and on (the table of Wald et al. 2006).

Needs target/release/kinetrace (cargo build --release) and the harness
(make -C ../shared/tools/embree-bench BUILD=$PWD/target/embree-bench deps all).
"""
import argparse, json, os, subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "..", "shared", "bench", "scenes")
EMBREE = os.path.join(ROOT, "target", "embree-bench", "embree-bench")
KT = os.path.join(ROOT, "target", "release", "kinetrace")
ALL = "bunny,dragon,fox,robot,marbles,explode,toys,forest"
STATIC = {"bunny", "dragon"}
# Embree's configuration per scene: rebuilt at low quality when it deforms incoherently,
# refitted otherwise, instanced where the scene instances (as in bench_packets.py).
EMBREE_FLAGS = {
    "fox": ["--update", "refit"], "robot": ["--update", "refit"],
    "marbles": ["--update", "rebuild", "--quality", "low"],
    "explode": ["--update", "rebuild", "--quality", "low"],
    "toys": ["--instancing", "on", "--update", "refit"],
    "forest": ["--instancing", "on", "--update", "refit"],
}


def median(xs):
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def run(cmd):
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    rows = [json.loads(l) for l in out.splitlines() if l.startswith("{")]
    summary = [r for r in rows if r.get("summary")][0]
    frames = [r for r in rows if not r.get("summary")]
    summary["total_ms"] = median([r["update_ms"] + r["primary_ms"] + r["shadow_ms"] for r in frames])
    return summary, frames


def build_ms(scene, s, frames):
    """Static scenes: the first build; animated ones: the median per-frame update."""
    if scene in STATIC:
        return s["initial_build_ms"]
    return median([f["update_ms"] for f in frames])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", default=ALL)
    ap.add_argument("--out", default=None)
    ap.add_argument("--frames", type=int, default=None, help="frames per animated scene")
    ap.add_argument("--counters", action="store_true")
    a = ap.parse_args()
    log = open(a.out, "w") if a.out else None
    lines = ["| scene | tracer | build / update ms | primary Mray/s | shadow Mray/s | tri/primary ray | cells or nodes/primary ray | total ms |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    counters = ["| scene | grid tri/primary ray: neither | mailbox | culling | both | kd-tree | BVH |",
                "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for scene in a.scenes.split(","):
        path = os.path.join(SCENES, scene + ".glb")
        if scene in STATIC:
            frames = ["--frames", "10"]
        else:
            frames = [] if a.frames is None else ["--frames", str(a.frames)]
        for trace in ("single", "packet16"):
            s, rows = run([EMBREE, path, "--trace", trace] + frames + EMBREE_FLAGS.get(scene, []))
            if log:
                for r in rows + [s]:
                    log.write(json.dumps({"tracer": f"embree {trace}", **r}) + "\n")
            b = s["initial_build_ms"] if scene in STATIC else median([r["update_ms"] for r in rows])
            lines.append(f"| {scene} | Embree {trace} | {b:.2f} | {s['mrays_primary']:.2f} | {s['mrays_shadow']:.2f} | | | {s['total_ms']:.2f} |")
        per = {}
        for accel in ("grid", "kdtree", "bvh"):
            for trace in ("single", "packet"):
                s, rows = run([KT, "bench", path, "--json", "--accel", accel, "--trace", trace] + frames)
                per[(accel, trace)] = (s, rows)
                if log:
                    for r in rows + [s]:
                        log.write(json.dumps({"tracer": f"kinetrace {accel} {trace}", **r}) + "\n")
                name = {("grid", "single"): "grid 3D-DDA", ("grid", "packet"): "grid CGT",
                        ("kdtree", "single"): "kd-tree single", ("kdtree", "packet"): "kd-tree packets",
                        ("bvh", "single"): "BVH single", ("bvh", "packet"): "BVH packets"}[(accel, trace)]
                tri = median([r["primary_tri_tests_per_ray"] for r in rows])
                nodes = median([r["primary_nodes_per_ray"] for r in rows])
                lines.append(f"| {scene} | kinetrace {name} | {build_ms(scene, s, rows):.2f} | {s['mrays_primary']:.2f} | {s['mrays_shadow']:.2f} | {tri:.2f} | {nodes:.2f} | {s['total_ms']:.2f} |")
        g1, g2 = per[("grid", "single")][0], per[("grid", "packet")][0]
        lines.append(f"| {scene} | CGT / 3D-DDA | | **{g2['mrays_primary'] / g1['mrays_primary']:.1f}x** | **{g2['mrays_shadow'] / g1['mrays_shadow']:.1f}x** | | | |")
        if a.counters:
            cells = []
            for mb, cull in (("off", "off"), ("on", "off"), ("off", "on"), ("on", "on")):
                s, rows = run([KT, "bench", path, "--json", "--accel", "grid", "--trace", "packet",
                               "--grid-mailbox", mb, "--grid-cull", cull, "--frames", "1", "--no-warmup"])
                cells.append(median([r["primary_tri_tests_per_ray"] for r in rows]))
            kd = median([r["primary_tri_tests_per_ray"] for r in per[("kdtree", "packet")][1]])
            bvh = median([r["primary_tri_tests_per_ray"] for r in per[("bvh", "packet")][1]])
            counters.append(f"| {scene} | " + " | ".join(f"{c:.2f}" for c in cells) + f" | {kd:.2f} | {bvh:.2f} |")
        print(f"done {scene}", flush=True)
    print("\n".join(lines))
    if a.counters:
        print()
        print("\n".join(counters))


if __name__ == "__main__":
    main()
