"""The living room (../shared/scenes/living-room/scene.json) as geometry only, for timing
the renderer against Mitsuba 3 on a real interior: every material is Lambertian at its
mean albedo (scene.json's `albedo`), textures and opacity masks dropped, shapes whose
material says `omit` left out, geometric normals (Mitsuba: `face_normals`), the sky map
with its to_world, the camera's to_world. Writes a facade scene and a Mitsuba 3 XML scene
that describe the same thing.

    python3 tests/tools/living_room_flat.py [--constant-sky] [SCENE_DIR] [OUT_DIR] [WIDTH HEIGHT]

SCENE_DIR defaults to ../shared/scenes/living-room beside the checkout, OUT_DIR to
/tmp/living-room-flat, the resolution to 320x180. Writes OUT_DIR/scene.yaml and
OUT_DIR/scene.xml (both name the OBJ and EXR files by absolute path). `--constant-sky`
replaces the sky map by a constant white sky (the geometry's share of the render time;
OUT_DIR then defaults to /tmp/living-room-const).
"""

import json
import os
import sys

here = os.path.dirname(os.path.abspath(__file__))
constant_sky = "--constant-sky" in sys.argv
argv = [a for a in sys.argv if a != "--constant-sky"]
src = os.path.abspath(
    argv[1] if len(argv) > 1 else os.path.join(here, "../../../shared/scenes/living-room")
)
default_out = "/tmp/living-room-const" if constant_sky else "/tmp/living-room-flat"
out = os.path.abspath(argv[2] if len(argv) > 2 else default_out)
width, height = (int(argv[3]), int(argv[4])) if len(argv) > 4 else (320, 180)
scene = json.load(open(os.path.join(src, "scene.json")))
os.makedirs(out, exist_ok=True)


def rows(m):
    return "[" + ", ".join("[" + ", ".join(repr(float(x)) for x in r) + "]" for r in m) + "]"


def flat(m):
    return " ".join(repr(float(x)) for r in m for x in r)


materials = {k: v for k, v in scene["materials"].items() if not v.get("omit")}
shapes = [s for s in scene["shapes"] if s["material"] in materials]
cam, env = scene["camera"], scene["environment"]

# facade's scene: camera to_world has Mitsuba's meaning (columns left, up, forward,
# position), the environment's transform and lookup follow Mitsuba 3's envmap.
y = ["materials:"]
for name, m in materials.items():
    a = ", ".join(repr(float(x)) for x in m["albedo"])
    y.append(f"  {name}: {{ diffuse: [{a}], two_sided: {str(m['two_sided']).lower()} }}")
y.append("objects:")
for s in shapes:
    y.append(f"  - shape: obj")
    y.append(f"    file: {json.dumps(os.path.join(src, s['obj']))}")
    y.append(f"    material: {s['material']}")
    y.append("    normals: face")
    y.append(f"    transform: {{ matrix: {rows(s['matrix'])} }}")
y.append("cameras:")
y.append("  main:")
y.append(f"    to_world: {rows(cam['to_world'])}")
y.append(f"    fov: {cam['fov_deg']}")
y.append(f"    fov_axis: {cam['fov_axis']}")
y.append(f"    resolution: [{width}, {height}]")
y.append("environment:")
if constant_sky:
    y.append("  constant: [1.0, 1.0, 1.0]")
else:
    y.append(f"  map: {json.dumps(os.path.join(src, env['file']))}")
    y.append(f"  transform: {{ matrix: {rows(env['to_world'])} }}")
open(os.path.join(out, "scene.yaml"), "w").write("\n".join(y) + "\n")

x = ['<scene version="3.0.0">', '  <integrator type="path"><integer name="max_depth" value="-1"/></integrator>']
x.append('  <sensor type="perspective">')
x.append(f'    <float name="fov" value="{cam["fov_deg"]}"/><string name="fov_axis" value="{cam["fov_axis"]}"/>')
x.append(f'    <transform name="to_world"><matrix value="{flat(cam["to_world"])}"/></transform>')
x.append('    <sampler type="independent"><integer name="sample_count" value="16"/></sampler>')
x.append(f'    <film type="hdrfilm"><integer name="width" value="{width}"/><integer name="height" value="{height}"/>')
x.append('      <rfilter type="box"/></film>')
x.append("  </sensor>")
for name, m in materials.items():
    a = ", ".join(repr(float(v)) for v in m["albedo"])
    bsdf = f'<bsdf type="diffuse"><rgb name="reflectance" value="{a}"/></bsdf>'
    if m["two_sided"]:
        bsdf = f'<bsdf type="twosided">{bsdf}</bsdf>'
    x.append("  " + bsdf.replace("<bsdf type=", f'<bsdf id="{name}" type=', 1))
for s in shapes:
    x.append('  <shape type="obj">')
    x.append(f'    <string name="filename" value="{os.path.join(src, s["obj"])}"/>')
    x.append('    <boolean name="face_normals" value="true"/>')
    x.append(f'    <transform name="to_world"><matrix value="{flat(s["matrix"])}"/></transform>')
    x.append(f'    <ref id="{s["material"]}"/>')
    x.append("  </shape>")
if constant_sky:
    x.append('  <emitter type="constant"><rgb name="radiance" value="1, 1, 1"/></emitter>')
else:
    x.append('  <emitter type="envmap">')
    x.append(f'    <string name="filename" value="{os.path.join(src, env["file"])}"/>')
    x.append(f'    <transform name="to_world"><matrix value="{flat(env["to_world"])}"/></transform>')
    x.append("  </emitter>")
x.append("</scene>")
open(os.path.join(out, "scene.xml"), "w").write("\n".join(x) + "\n")
print(f"wrote {out}/scene.yaml and {out}/scene.xml ({len(shapes)} shapes)")
