"""Mitsuba 3's render of the living room as facade renders examples/living-room/scene.yaml:
the same reduction of ../shared/scenes/living-room/scene.json (tests/tools/living_room.py),
the same textures (bitmap: sRGB-decoded, bilinear, repeat), the OBJs' vertex normals, the
leaves' mask, the sky, camera and box filter; `path` with max_depth -1. Writes the
reference tests/living_room.rs compares with (tests/data/living-room/):

    pip install mitsuba==3.9.1 numpy   # llvm_* variants: apt-get install libllvm19
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        python3 tests/tools/living_room_mitsuba.py [W H SPP [OUT.exr]]

Defaults: 160 x 90, 2048 spp (a few minutes on 2 cores), written as half-float RGB.
The mask's opacity is the PNG's alpha channel, given to Mitsuba as a one-channel `raw`
bitmap: Mitsuba's bitmap texture drops alpha and would read the leaf's colour instead.
"""

import os
import sys
import time

import drjit as dr
import mitsuba as mi
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import living_room  # noqa: E402

args = sys.argv[1:]
width, height, spp = (int(a) for a in args[:3]) if len(args) >= 3 else (160, 90, 2048)
out = (
    args[3]
    if len(args) > 3
    else os.path.join(living_room.REPO, "tests/data/living-room", f"mitsuba3_living_room_{width}x{height}_{spp}spp.exr")
)

mi.set_variant("llvm_ad_rgb")
s = living_room.scene()
shared = living_room.SHARED


def alpha_of(path):
    rgba = np.array(mi.Bitmap(os.path.join(shared, path)))
    assert rgba.ndim == 3 and rgba.shape[2] == 4, f"{path} has no alpha channel"
    scale = 255.0 if rgba.dtype == np.uint8 else 65535.0 if rgba.dtype == np.uint16 else 1.0
    return mi.Bitmap(np.ascontiguousarray(rgba[:, :, 3:4].astype(np.float32) / scale))


def bsdf(m):
    if "albedo_texture" in m:
        reflectance = {"type": "bitmap", "filename": os.path.join(shared, m["albedo_texture"])}
    else:
        reflectance = {"type": "rgb", "value": m["albedo"]}
    b = {"type": "diffuse", "reflectance": reflectance}
    if m["two_sided"]:
        b = {"type": "twosided", "bsdf": b}
    if "opacity_texture" in m:
        b = {
            "type": "mask",
            "opacity": {"type": "bitmap", "bitmap": alpha_of(m["opacity_texture"]), "raw": True},
            "bsdf": b,
        }
    return b


cam = s["camera"]
env = s["environment"]
scene = {
    "type": "scene",
    "integrator": {"type": "path", "max_depth": -1},
    "sensor": {
        "type": "perspective",
        "fov": cam["fov_deg"],
        "fov_axis": cam["fov_axis"],
        "to_world": mi.ScalarTransform4f(cam["to_world"]),
        "film": {
            "type": "hdrfilm",
            "width": width,
            "height": height,
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
        },
        "sampler": {"type": "independent", "sample_count": spp},
    },
    "sky": {
        "type": "envmap",
        "filename": os.path.join(shared, env["file"]),
        "to_world": mi.ScalarTransform4f(env["to_world"]),
    },
}
bsdfs = {name: bsdf(m) for name, m in s["materials"].items()}
for i, sh in enumerate(s["shapes"]):
    scene[f"shape{i:02d}"] = {
        "type": "obj",
        "filename": os.path.join(shared, sh["obj"]),
        "to_world": mi.ScalarTransform4f(sh["matrix"]),
        "bsdf": bsdfs[sh["material"]],
    }
scene = mi.load_dict(scene)

start = time.perf_counter()
# In passes of at most 256 spp (one kernel of all samples would not fit in memory), each
# with its own seed; the mean of equal passes is the render at their total spp.
passes = max(1, spp // 256)
per = spp // passes
total = None
for k in range(passes):
    img = mi.render(scene, spp=per, seed=k)
    total = img if total is None else total + img
    dr.eval(total)
img = np.array(total) / passes
seconds = time.perf_counter() - start
os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
mi.Bitmap(img[:, :, :3].astype(np.float16), pixel_format=mi.Bitmap.PixelFormat.RGB).write(out)
mean = img[:, :, :3].reshape(-1, 3).mean(axis=0)
print(
    f"mitsuba {mi.__version__}: living room {width}x{height} {passes * per} spp in {seconds:.1f} s; "
    f"mean RGB {mean[0]:.6f} {mean[1]:.6f} {mean[2]:.6f}; wrote {out}"
)
