#!/usr/bin/env python3
"""Issue 4's measurement: kinetrace's single rays and packets beside Embree's `--trace single`
and `--trace packet16`, on every protocol scene, the tracers taking turns scene by scene in one
run, and the animated scenes' median total frame time against Embree's best configuration.

    python3 scripts/bench_packets.py [--scenes bunny,dragon,...] [--out rows.jsonl] [--repeat N]
        [--kinetrace LABEL=PATH ...]

With --kinetrace given several times, each binary takes its turn beside Embree in every round
(a refactor's before and after in one run); the tables get a pair of rows per binary.

With --repeat N every configuration of a scene runs N times, the rounds taking turns, and
each keeps its fastest run (lowest median total frame time): on a machine whose speed swings
by tens of percent for tens of seconds at a time, one run per configuration compares phases.

Needs target/release/kinetrace (cargo build --release) and the harness
(make -C ../shared/tools/embree-bench BUILD=$PWD/target/embree-bench deps all).
Prints a markdown table (the one in BENCHMARKS.md).
"""
import argparse, json, os, platform, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "..", "shared", "bench", "scenes")
EMBREE = os.path.join(ROOT, "target", "embree-bench", "embree-bench")
KT = os.path.join(ROOT, "target", "release", "kinetrace")
ALL = "bunny,dragon,fox,robot,marbles,explode,toys,forest"
STATIC = {"bunny", "dragon"}

# Embree update configurations per scene; the first is the one single/packet throughput is
# compared with, all of them (with packet16) compete for "Embree's best" total frame time.
# Without instancing, refit keeps one flattened world BVH and refits only what moved: on
# forest (a static world around one small moving fox) it is Embree's fastest configuration.
UPDATE = {
    "toys": [("rebuild", []), ("instancing+refit", ["--instancing", "on", "--update", "refit"]),
             ("flat refit", ["--update", "refit"])],
    "forest": [("instancing+refit", ["--instancing", "on", "--update", "refit"]),
               ("flat refit", ["--update", "refit"]),
               ("rebuild low", ["--update", "rebuild", "--quality", "low"])],
}
for _s in ("fox", "robot", "marbles", "explode"):
    UPDATE[_s] = [("refit", ["--update", "refit"]), ("rebuild low", ["--update", "rebuild", "--quality", "low"])]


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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", default=ALL)
    ap.add_argument("--out", default=None)
    ap.add_argument("--static-frames", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--kinetrace", action="append", default=None,
                    help="LABEL=PATH of a kinetrace binary (repeatable; default target/release/kinetrace)")
    a = ap.parse_args()
    kts = [tuple(k.split("=", 1)) if "=" in k else (os.path.basename(k), k) for k in (a.kinetrace or [])]
    kts = kts or [("", KT)]
    log = open(a.out, "w") if a.out else None
    head = ("| scene | tracer | primary Mray/s | shadow Mray/s | box/ray | tri/ray | total ms "
            "| primary vs Embree | shadow vs Embree |")
    lines = [head, "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    totals = ["| scene | Embree best (config) | ms | kinetrace packets ms | ratio |",
              "| --- | --- | ---: | ---: | ---: |"]
    # Throughput against Embree's fastest packet16 configuration per phase (where a scene
    # has several, the first table compares with the first).
    rates = ["| scene | Embree packet16 best primary (config) | Mray/s | kinetrace | ratio "
             "| Embree packet16 best shadow (config) | Mray/s | kinetrace | ratio |",
             "| --- | --- | ---: | ---: | ---: | --- | ---: | ---: | ---: |"]
    for scene in a.scenes.split(","):
        path = os.path.join(SCENES, scene + ".glb")
        frames = ["--frames", str(a.static_frames)] if scene in STATIC else []
        configs = UPDATE.get(scene, [("", [])])
        res = {}

        def keep(key, s):
            if key not in res or s["total_ms"] < res[key]["total_ms"]:
                res[key] = s

        for rnd in range(a.repeat):
            for trace in ("single", "packet16"):
                for label, flags in configs:
                    s, rows = run([EMBREE, path, "--trace", trace] + frames + flags)
                    keep(("embree", trace, label), s)
                    if log:
                        for r in rows + [s]:
                            log.write(json.dumps({"tracer": f"embree {trace} {label}", "round": rnd, **r}) + "\n")
            for kl, kpath in kts:
                for trace in ("single", "auto"):
                    s, rows = run([kpath, "bench", path, "--json", "--trace", trace] + frames)
                    keep(("kt", kl, trace), s)
                    if log:
                        for r in rows + [s]:
                            log.write(json.dumps({"tracer": f"kinetrace {kl} {trace}".replace("  ", " "),
                                                  "round": rnd, **r}) + "\n")
        first = configs[0][0]
        es, ep = res[("embree", "single", first)], res[("embree", "packet16", first)]
        cfg = f" ({first})" if first else ""
        lines.append(f"| {scene} | Embree single{cfg} | {es['mrays_primary']:.2f} | {es['mrays_shadow']:.2f} | | | {es['total_ms']:.2f} | | |")
        lines.append(f"| {scene} | Embree packet16{cfg} | {ep['mrays_primary']:.2f} | {ep['mrays_shadow']:.2f} | | | {ep['total_ms']:.2f} | | |")
        best = min(((k, v) for k, v in res.items() if k[0] == "embree"), key=lambda kv: kv[1]["total_ms"])
        (_, trace, label), bs = best
        for kl, _ in kts:
            ks, kp = res[("kt", kl, "single")], res[("kt", kl, "auto")]
            name = f"kinetrace {kl}".strip()
            lines.append(f"| {scene} | {name} single | {ks['mrays_primary']:.2f} | {ks['mrays_shadow']:.2f} | "
                         f"{ks['box_tests_per_ray']:.1f} | {ks['tri_tests_per_ray']:.1f} | {ks['total_ms']:.2f} | "
                         f"**{ks['mrays_primary'] / es['mrays_primary']:.2f}x** single | **{ks['mrays_shadow'] / es['mrays_shadow']:.2f}x** single |")
            lines.append(f"| {scene} | {name} packets | {kp['mrays_primary']:.2f} | {kp['mrays_shadow']:.2f} | "
                         f"{kp['box_tests_per_ray']:.1f} | {kp['tri_tests_per_ray']:.1f} | {kp['total_ms']:.2f} | "
                         f"**{kp['mrays_primary'] / ep['mrays_primary']:.2f}x** packet16 | **{kp['mrays_shadow'] / ep['mrays_shadow']:.2f}x** packet16 |")
            totals.append(f"| {scene} | {trace} {label} | {bs['total_ms']:.2f} | {kp['total_ms']:.2f}{' (' + kl + ')' if kl else ''} | "
                          f"**{kp['total_ms'] / bs['total_ms']:.2f}x** |")
            row = f"| {scene}{' (' + kl + ')' if kl else ''} "
            for phase in ("primary", "shadow"):
                key = "mrays_" + phase
                (_, _, plabel), bp = max(((k, v) for k, v in res.items() if k[:2] == ("embree", "packet16")),
                                         key=lambda kv: kv[1][key])
                row += (f"| {plabel or '-'} | {bp[key]:.2f} | {kp[key]:.2f} | "
                        f"**{kp[key] / bp[key]:.2f}x** ")
            rates.append(row + "|")
        print(lines[-1], file=sys.stderr)
    print("\n".join(lines))
    print()
    print("\n".join(totals))
    print()
    print("\n".join(rates))
    print(f"\nmachine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; ratios are kinetrace / Embree.")


if __name__ == "__main__":
    sys.exit(main())
