"""The living room (../shared/scenes/living-room/scene.json: Bitterli's Mitsuba port of
"The Grey & White Room" by Wig42, CC-BY 3.0) as a facade scene file, so that
examples/living-room/scene.yaml is made, not hand-edited:

    python3 tests/tools/living_room.py [--resolution W H] > examples/living-room/scene.yaml

What scene.json already reduced stays reduced (plastic keeps its diffuse part, metal is
grey diffuse); what it leaves out (`omit`: the clear glass) is left out with the shapes
that use it. Textured materials take their texture as the albedo (scene.json's `albedo`
for them is only the texture's mean); `opacity_texture` becomes a `mask` (the image's
alpha channel). The camera and the environment keep scene.json's matrices: both files
use Mitsuba's conventions (camera columns left, up, forward, position; the envmap's
`to_world`). tests/tools/living_room_mitsuba.py renders the same reduction in Mitsuba 3,
through `scene()` below.
"""

import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
SHARED = os.path.join(os.path.dirname(REPO), "shared", "scenes", "living-room")
# The scene file lives in examples/living-room/; the shared folder is the repo's sibling.
FROM_YAML = "../../../shared/scenes/living-room"
IDENTITY = [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]]


def scene():
    """scene.json, with the left-out materials and their shapes removed."""
    with open(os.path.join(SHARED, "scene.json")) as f:
        s = json.load(f)
    omitted = {name for name, m in s["materials"].items() if m.get("omit")}
    s["materials"] = {n: m for n, m in s["materials"].items() if n not in omitted}
    s["shapes"] = [sh for sh in s["shapes"] if sh["material"] not in omitted]
    return s


def num(x):
    """A number as YAML writes it, shortest exact form."""
    return repr(float(x)) if x != int(x) else str(int(x))


def matrix(m):
    return "[" + ", ".join("[" + ", ".join(num(v) for v in row) + "]" for row in m) + "]"


def yaml(resolution):
    s = scene()
    out = [
        "# The living room: Bitterli's Mitsuba port of \"The Grey & White Room\" by Wig42",
        "# (CC-BY 3.0). Made by tests/tools/living_room.py from",
        "# ../shared/scenes/living-room/scene.json; do not edit by hand.",
        "materials:",
    ]
    for name, m in s["materials"].items():
        keys = []
        if "albedo_texture" in m:
            keys.append(f"texture: {FROM_YAML}/{m['albedo_texture']}")
        else:
            keys.append("diffuse: [" + ", ".join(num(c) for c in m["albedo"]) + "]")
        if "opacity_texture" in m:
            keys.append(f"mask: {FROM_YAML}/{m['opacity_texture']}")
        if m["two_sided"]:
            keys.append("two_sided: true")
        out.append(f"  {name}: {{ " + ", ".join(keys) + " }")
    out.append("objects:")
    for sh in s["shapes"]:
        name = os.path.splitext(os.path.basename(sh["obj"]))[0]
        line = f"  - {{ name: {name}, shape: obj, file: {FROM_YAML}/{sh['obj']}, material: {sh['material']}"
        if sh["matrix"] != IDENTITY:
            line += f", transform: {{ matrix: {matrix(sh['matrix'])} }}"
        out.append(line + " }")
    cam = s["camera"]
    w, h = resolution or (cam["width"], cam["height"])
    out += [
        "cameras:",
        "  main:",
        f"    to_world: {matrix(cam['to_world'])}",
        f"    fov: {num(cam['fov_deg'])}",
        f"    fov_axis: {cam['fov_axis']}",
        f"    resolution: [{w}, {h}]",
    ]
    env = s["environment"]
    assert env["type"] == "equirectangular"
    out += [
        "environment:",
        f"  map: {FROM_YAML}/{env['file']}",
        f"  transform: {{ matrix: {matrix(env['to_world'])} }}",
    ]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    args = sys.argv[1:]
    res = None
    if args[:1] == ["--resolution"]:
        res = (int(args[1]), int(args[2]))
    sys.stdout.write(yaml(res))
