"""Adds lights to a protocol scene, for measuring what each extra light costs.

python3 scripts/add_lights.py SCENE.glb OUT.glb N

Light 1 is a spot light of the scene's point light's intensity, placed mirrored through the
scene's vertical axis and aimed at the origin (cones 0.4 / 0.7 rad); light 2 a directional
light tilted 45 degrees down, of half the irradiance the point light gives at the origin.
"""
import json, struct, sys, math
src, dst, extra = sys.argv[1], sys.argv[2], int(sys.argv[3])
b = open(src, 'rb').read()
jl = struct.unpack('<I', b[12:16])[0]
j = json.loads(b[20:20 + jl])
rest = b[20 + jl:]
lights = j['extensions']['KHR_lights_punctual']['lights']
base = [n for n in j['nodes'] if 'extensions' in n and 'KHR_lights_punctual' in n['extensions']][0]
t = base['translation']
d2 = sum(x * x for x in t)
scene = j['scenes'][j.get('scene', 0)]
for k in range(extra):
    if k % 2 == 0:  # a spot from the other side, aimed down at the centre
        lights.append({"type": "spot", "intensity": lights[0]['intensity'], "spot": {"innerConeAngle": 0.4, "outerConeAngle": 0.7}})
        p = [-t[0], t[1], -t[2]]
        fwd = [-x for x in p]; n = math.sqrt(sum(x*x for x in fwd)); fwd = [x / n for x in fwd]
        # rotation taking -Z to fwd
        z = [0, 0, -1]; ax = [z[1]*fwd[2]-z[2]*fwd[1], z[2]*fwd[0]-z[0]*fwd[2], z[0]*fwd[1]-z[1]*fwd[0]]
        s = math.sqrt(sum(x*x for x in ax)); c = sum(a*b for a, b in zip(z, fwd)); ang = math.atan2(s, c)
        ax = [x / s for x in ax]; h = math.sin(ang / 2)
        node = {"name": "spot%d" % k, "translation": p, "rotation": [ax[0]*h, ax[1]*h, ax[2]*h, math.cos(ang/2)], "extensions": {"KHR_lights_punctual": {"light": len(lights) - 1}}}
    else:  # a low sun
        lights.append({"type": "directional", "intensity": 0.5 * lights[0]['intensity'] / d2})
        node = {"name": "sun%d" % k, "rotation": [-0.3826834, 0.0, 0.0, 0.9238795], "extensions": {"KHR_lights_punctual": {"light": len(lights) - 1}}}
    j['nodes'].append(node)
    scene['nodes'].append(len(j['nodes']) - 1)
js = json.dumps(j).encode()
js += b' ' * ((4 - len(js) % 4) % 4)
out = b[:12] + struct.pack('<I', len(js)) + b'JSON' + js + rest
out = out[:8] + struct.pack('<I', len(out)) + out[12:]
open(dst, 'wb').write(out)
