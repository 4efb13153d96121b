#!/usr/bin/env python3
"""A glTF binary scene moved and scaled whole, camera and lights with it: every root node of
the default scene put under one new root node with `--scale` and a translation of
`--diagonals` times the scene's diagonal (along a fixed unit direction), so that in exact
arithmetic every image and shadow is the same. For the far-from-origin shadow checks
(tests/shadow_far.rs does the same inside the engine; this is for the CLI and the Embree
harness).

    python3 scripts/move_scene.py IN.glb OUT.glb --diagonals 1000 [--scale 1]
"""
import argparse, json, struct, sys


def read_glb(path):
    data = open(path, "rb").read()
    if data[:4] != b"glTF":
        sys.exit(f"{path}: not a binary glTF")
    n = struct.unpack("<I", data[12:16])[0]
    js = json.loads(data[20:20 + n])
    rest = data[20 + n:]
    return js, rest


def diagonal(js, bin_chunk):
    """The diagonal of the POSITION accessors' min/max boxes (node transforms ignored: the
    scenes' meshes sit near the origin at their own scale)."""
    lo, hi = [float("inf")] * 3, [float("-inf")] * 3
    for m in js.get("meshes", []):
        for p in m["primitives"]:
            a = js["accessors"][p["attributes"]["POSITION"]]
            for k in range(3):
                lo[k] = min(lo[k], a["min"][k])
                hi[k] = max(hi[k], a["max"][k])
    return sum((h - l) ** 2 for l, h in zip(lo, hi)) ** 0.5


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--diagonals", type=float, default=1000.0)
    ap.add_argument("--scale", type=float, default=1.0)
    a = ap.parse_args()
    js, rest = read_glb(a.src)
    d = diagonal(js, rest) * a.scale
    direction = (0.6, -0.48, 0.64)
    scene = js["scenes"][js.get("scene", 0)]
    root = {"name": "moved", "children": scene["nodes"],
            "translation": [c * a.diagonals * d for c in direction],
            "scale": [a.scale] * 3}
    js["nodes"].append(root)
    scene["nodes"] = [len(js["nodes"]) - 1]
    j = json.dumps(js).encode()
    j += b" " * ((-len(j)) % 4)
    out = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(j) + len(rest))
    out += struct.pack("<II", len(j), 0x4E4F534A) + j + rest
    open(a.dst, "wb").write(out)
    print(f"{a.dst}: {a.src} scaled {a.scale}, moved {a.diagonals} diagonals ({a.diagonals * d:g})")


if __name__ == "__main__":
    sys.exit(main())
