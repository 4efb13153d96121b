#!/usr/bin/env python3
"""Runs `kinetrace bench` beside the Embree reference harness on the protocol's scenes, the two
tracers taking turns scene by scene, and prints a markdown table of the ratios.

    python3 scripts/bench_vs_embree.py [--scenes bunny,dragon,toys] [--rounds 1] [--out rows.jsonl]

Needs target/release/kinetrace (cargo build --release) and the harness
(make -C ../shared/tools/embree-bench BUILD=$PWD/target/embree-bench deps all).
"""
import argparse, json, os, platform, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "..", "shared", "bench", "scenes")
EMBREE = os.path.join(ROOT, "target", "embree-bench", "embree-bench")
KT = os.path.join(ROOT, "target", "release", "kinetrace")

STATIC = {"bunny", "dragon"}

# Embree configurations per scene: (label, extra flags).
EMBREE_CONFIGS = {
    "toys": [("single, rebuild", []), ("single, instancing+refit", ["--instancing", "on", "--update", "refit"])],
    "forest": [("single, refit, instancing", ["--instancing", "on", "--update", "refit"]),
               ("single, rebuild low", ["--update", "rebuild", "--quality", "low"])],
}
for _deforming in ("fox", "robot", "marbles", "explode"):
    EMBREE_CONFIGS[_deforming] = [("single, refit", ["--update", "refit"]),
                                  ("single, rebuild low", ["--update", "rebuild", "--quality", "low"])]


def total_median(rows):
    t = sorted(r["update_ms"] + r["primary_ms"] + r["shadow_ms"] for r in rows)
    n = len(t)
    return t[n // 2] if n % 2 else 0.5 * (t[n // 2 - 1] + t[n // 2])


def summary(cmd):
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    rows = [json.loads(l) for l in out.splitlines() if l.startswith("{")]
    return [r for r in rows if r.get("summary")][0], [r for r in rows if not r.get("summary")]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", default="bunny,dragon,toys")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--out", default=None)
    ap.add_argument("--static-frames", type=int, default=10)
    a = ap.parse_args()
    log = open(a.out, "w") if a.out else None
    lines = ["| scene | tracer | build ms | update ms | primary Mray/s | shadow Mray/s | total ms | primary ratio | shadow ratio | build ratio | total ratio (vs best Embree) |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for scene in a.scenes.split(","):
        path = os.path.join(SCENES, scene + ".glb")
        for _ in range(a.rounds):
            configs = EMBREE_CONFIGS.get(scene, [("single", [])])
            # Static scenes: time 10 frames on both sides so one noisy frame does not decide.
            frames = ["--frames", str(a.static_frames)] if scene in STATIC else []
            embree = []
            for label, flags in configs:
                s, rows = summary([EMBREE, path, "--trace", "single"] + frames + flags)
                s["total_ms"] = total_median(rows)
                embree.append((label, s))
                if log:
                    for r in rows + [s]:
                        log.write(json.dumps({"tracer": "embree " + label, **r}) + "\n")
            k, rows = summary([KT, "bench", path, "--json"] + frames)
            k["total_ms"] = total_median(rows)
            if log:
                for r in rows + [k]:
                    log.write(json.dumps({"tracer": "kinetrace", **r}) + "\n")
            for label, e in embree:
                lines.append(f"| {scene} | Embree {label} | {e['initial_build_ms']:.1f} | {e['update_ms']:.2f} | "
                             f"{e['mrays_primary']:.2f} | {e['mrays_shadow']:.2f} | {e['total_ms']:.2f} | | | | |")
            best = embree[0][1]
            best_total = min(e["total_ms"] for _, e in embree)
            lines.append(f"| {scene} | **kinetrace** | {k['initial_build_ms']:.1f} | {k['update_ms']:.2f} | "
                         f"{k['mrays_primary']:.2f} | {k['mrays_shadow']:.2f} | {k['total_ms']:.2f} | "
                         f"{k['mrays_primary'] / best['mrays_primary']:.2f}x | {k['mrays_shadow'] / best['mrays_shadow']:.2f}x | "
                         f"{k['initial_build_ms'] / best['initial_build_ms']:.2f}x | {k['total_ms'] / best_total:.2f}x |")
    print("\n".join(lines))
    print(f"\nmachine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; ratios are kinetrace / Embree "
          f"(the first Embree row of each scene), build ratio < 1 means kinetrace builds faster.")


if __name__ == "__main__":
    sys.exit(main())
