#!/usr/bin/env python3
"""Writes assets/fence.glb: a lattice fence (a textured quad whose alpha mask cuts the holes,
alphaMode MASK) in front of a red cube on a chequered floor (vertex colours), lit by a point,
a spot and a directional light. Deterministic; needs Pillow for the PNG.

    python3 scripts/make_fence.py assets/fence.glb
"""
import io
import json
import math
import struct
import sys

from PIL import Image


def png_bytes():
    w, h = 256, 128
    img = Image.new("RGBA", (w, h))
    px = img.load()
    for y in range(h):
        for x in range(w):
            # Diagonal slats 6 texels wide every 32, both ways; a frame round the edge.
            a = (x + y) % 32 < 6 or (x - y) % 32 < 6
            edge = x < 8 or x >= w - 8 or y < 8 or y >= h - 8
            grain = 0.85 + 0.15 * math.sin(x * 0.3 + math.sin(y * 0.11) * 3)
            r, g, b = int(150 * grain), int(100 * grain), int(60 * grain)
            px[x, y] = (r, g, b, 255 if (a or edge) else 0)
    out = io.BytesIO()
    img.save(out, format="PNG")
    return out.getvalue()


class Builder:
    def __init__(self):
        self.bin = bytearray()
        self.views = []
        self.accessors = []

    def view(self, data, target=None):
        while len(self.bin) % 4:
            self.bin.append(0)
        v = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if target:
            v["target"] = target
        self.bin += data
        self.views.append(v)
        return len(self.views) - 1

    def floats(self, rows, kind):
        n = len(rows[0])
        data = b"".join(struct.pack("<%df" % n, *r) for r in rows)
        acc = {"bufferView": self.view(data, 34962), "componentType": 5126,
               "count": len(rows), "type": kind}
        if kind == "VEC3":
            acc["min"] = [min(r[i] for r in rows) for i in range(3)]
            acc["max"] = [max(r[i] for r in rows) for i in range(3)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def indices(self, idx):
        data = struct.pack("<%dI" % len(idx), *idx)
        self.accessors.append({"bufferView": self.view(data, 34963), "componentType": 5125,
                               "count": len(idx), "type": "SCALAR"})
        return len(self.accessors) - 1


def quad(b, corners, normal, uvs=None, colors=None):
    attrs = {"POSITION": b.floats(corners, "VEC3"), "NORMAL": b.floats([normal] * 4, "VEC3")}
    if uvs:
        attrs["TEXCOORD_0"] = b.floats(uvs, "VEC2")
    if colors:
        attrs["COLOR_0"] = b.floats(colors, "VEC4")
    return attrs, b.indices([0, 1, 2, 0, 2, 3])


def cube(b, c, s):
    pos, nrm, idx = [], [], []
    for axis in range(3):
        for sign in (-1, 1):
            n = [0, 0, 0]
            n[axis] = sign
            u, v = [(axis + 1) % 3, (axis + 2) % 3]
            base = len(pos)
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = [0, 0, 0]
                p[axis] = sign * s
                p[u], p[v] = du * s, dv * s
                pos.append([c[i] + p[i] for i in range(3)])
                nrm.append(n)
            tri = [0, 1, 2, 0, 2, 3] if sign > 0 else [0, 2, 1, 0, 3, 2]
            idx += [base + t for t in tri]
    return {"POSITION": b.floats(pos, "VEC3"), "NORMAL": b.floats(nrm, "VEC3")}, b.indices(idx)


def floor(b, n=8, size=10.0):
    pos, nrm, col, idx = [], [], [], []
    step = size / n
    for j in range(n):
        for i in range(n):
            x0, z0 = -size / 2 + i * step, -size / 2 + j * step
            c = [0.8, 0.8, 0.78, 1] if (i + j) % 2 == 0 else [0.35, 0.4, 0.45, 1]
            base = len(pos)
            for dx, dz in ((0, 0), (0, 1), (1, 1), (1, 0)):
                pos.append([x0 + dx * step, 0.0, z0 + dz * step])
                nrm.append([0, 1, 0])
                col.append(c)
            idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    return ({"POSITION": b.floats(pos, "VEC3"), "NORMAL": b.floats(nrm, "VEC3"),
             "COLOR_0": b.floats(col, "VEC4")}, b.indices(idx))


def look_at(eye, target):
    f = [target[i] - eye[i] for i in range(3)]
    l = math.sqrt(sum(x * x for x in f))
    f = [x / l for x in f]
    # Rotation taking -Z to f with +Y up: yaw about Y then pitch about X.
    yaw = math.atan2(-f[0], -f[2])
    pitch = math.asin(f[1])
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    # q = q_yaw * q_pitch
    return [cy * sp, sy * cp, -sy * sp, cy * cp]


def main(path):
    b = Builder()
    meshes, materials = [], []
    materials.append({"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1],
                                                                 "metallicFactor": 0}})
    materials.append({"name": "cube", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.15, 0.1, 1],
                                                                "metallicFactor": 0}})
    materials.append({"name": "fence", "alphaMode": "MASK", "alphaCutoff": 0.5, "doubleSided": True,
                      "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                               "metallicFactor": 0}})
    a, i = floor(b)
    meshes.append({"name": "floor", "primitives": [{"attributes": a, "indices": i, "material": 0}]})
    a, i = cube(b, [0.3, 0.6, -1.6], 0.6)
    meshes.append({"name": "cube", "primitives": [{"attributes": a, "indices": i, "material": 1}]})
    a, i = quad(b, [[-2, 0, 0], [2, 0, 0], [2, 2, 0], [-2, 2, 0]], [0, 0, 1],
                uvs=[[0, 1], [1, 1], [1, 0], [0, 0]])
    meshes.append({"name": "fence", "primitives": [{"attributes": a, "indices": i, "material": 2}]})
    image_view = b.view(png_bytes())
    eye = [1.2, 1.6, 5.0]
    doc = {
        "asset": {"version": "2.0", "generator": "kinetrace scripts/make_fence.py"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"name": "warm point", "type": "point", "color": [1.0, 0.85, 0.7], "intensity": 18.0},
            {"name": "blue spot", "type": "spot", "color": [0.4, 0.6, 1.0], "intensity": 60.0,
             "spot": {"innerConeAngle": 0.25, "outerConeAngle": 0.45}},
            {"name": "low sun", "type": "directional", "color": [1.0, 1.0, 0.95], "intensity": 1.2},
        ]}},
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2, 3, 4, 5, 6]}],
        "nodes": [
            {"name": "floor", "mesh": 0},
            {"name": "cube", "mesh": 1},
            {"name": "fence", "mesh": 2},
            {"name": "camera", "camera": 0, "translation": eye, "rotation": look_at(eye, [0, 0.9, -0.5])},
            {"name": "warm point", "translation": [2.5, 3.0, 2.5],
             "extensions": {"KHR_lights_punctual": {"light": 0}}},
            {"name": "blue spot", "translation": [-3.0, 4.0, 1.5],
             "rotation": look_at([-3.0, 4.0, 1.5], [0.0, 0.5, -1.0]),
             "extensions": {"KHR_lights_punctual": {"light": 1}}},
            {"name": "low sun", "rotation": look_at([0, 0, 0], [0.7, -0.35, -0.6]),
             "extensions": {"KHR_lights_punctual": {"light": 2}}},
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.05}}],
        "meshes": meshes,
        "materials": materials,
        "textures": [{"sampler": 0, "source": 0}],
        "samplers": [{"magFilter": 9729, "minFilter": 9729, "wrapS": 33071, "wrapT": 33071}],
        "images": [{"name": "lattice", "mimeType": "image/png", "bufferView": image_view}],
        "buffers": [{"byteLength": 0}],
        "bufferViews": b.views,
        "accessors": b.accessors,
    }
    while len(b.bin) % 4:
        b.bin.append(0)
    doc["buffers"][0]["byteLength"] = len(b.bin)
    js = json.dumps(doc, separators=(",", ":")).encode()
    while len(js) % 4:
        js += b" "
    out = b"glTF" + struct.pack("<II", 2, 12 + 8 + len(js) + 8 + len(b.bin))
    out += struct.pack("<I4s", len(js), b"JSON") + js
    out += struct.pack("<I4s", len(b.bin), b"BIN\0") + bytes(b.bin)
    open(path, "wb").write(out)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "assets/fence.glb")
