#!/usr/bin/env python3
"""The seed's two columns on the protocol's scenes: `kinetrace bench` shading every frame (the
full column: update, primary, shadow, shading; the raycast column: update, primary, flat
shading), beside the Embree harness's traced part (update + primary + shadow, its first
configuration per scene, traced as 16-ray packets), the two taking turns scene by scene. Prints a markdown table.

    python3 scripts/bench_shading.py [--scenes bunny,...] [--out rows.jsonl]

Needs target/release/kinetrace and target/embree-bench/embree-bench (see bench_vs_embree.py).
"""
import argparse, json, os, platform, sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_vs_embree import EMBREE, EMBREE_CONFIGS, KT, SCENES, STATIC, summary, total_median

ALL = "bunny,dragon,toys,fox,robot,marbles,explode,forest"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", default=ALL)
    ap.add_argument("--out", default=None)
    ap.add_argument("--static-frames", type=int, default=10)
    a = ap.parse_args()
    log = open(a.out, "w") if a.out else None
    lines = ["| scene | update ms | primary ms | shadow ms | traced ms | shading ms | shading / traced | flat shading ms | raycast fps | full fps | Embree traced ms | whole frame / Embree traced |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for scene in a.scenes.split(","):
        path = os.path.join(SCENES, scene + ".glb")
        frames = ["--frames", str(a.static_frames)] if scene in STATIC else []
        label, flags = EMBREE_CONFIGS.get(scene, [("single", [])])[0]
        # Embree's packets (its fastest mode here), with the scene's first update choice.
        label = label.replace("single", "packet16")
        e, erows = summary([EMBREE, path, "--trace", "packet16"] + frames + flags)
        e_total = total_median(erows)
        k, rows = summary([KT, "bench", path, "--json"] + frames)
        if log:
            for r in erows + [e]:
                log.write(json.dumps({"tracer": "embree " + label, **r}) + "\n")
            for r in rows + [k]:
                log.write(json.dumps({"tracer": "kinetrace", **r}) + "\n")
        traced = k["total_ms"]
        whole = sorted(r["update_ms"] + r["primary_ms"] + r["shadow_ms"] + r["shade_ms"] for r in rows)
        whole = whole[len(whole) // 2]
        lines.append(f"| {scene} | {k['update_ms']:.2f} | {k['primary_ms']:.2f} | {k['shadow_ms']:.2f} | {traced:.2f} | "
                     f"{k['shade_ms']:.2f} | {100 * k['shade_share']:.0f} % | {k['raycast_shade_ms']:.2f} | "
                     f"{k['raycast_fps']:.1f} | {k['full_fps']:.1f} | {e_total:.2f} ({label}) | {whole / e_total:.2f}x |")
        print(lines[-1], file=sys.stderr)
    print("\n".join(lines))
    print(f"\nmachine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; medians over the "
          f"timed frames; shading / traced is the median of each frame's ratio.")


if __name__ == "__main__":
    sys.exit(main())
