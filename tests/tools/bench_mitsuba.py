"""Mitsuba 3's side of the renderer benchmark (`cargo run --release --example bench_render`):
the same sets, resolution, filter, depth and spp, render time only.

    pip install mitsuba==3.9.1 && apt-get install libllvm19   # llvm_* variants need it
    export DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so
    python3 tests/tools/bench_mitsuba.py [--variant V] [--spp N] [--runs N] [SET ...]

SET is `cornell` (Mitsuba's own `cornell_box()` at 256x256, 64 spp: the scene of
../shared/reference/cornell-box), or a Mitsuba XML file whose film and spp are used
(default 16 spp): the living room from `tests/tools/living_room_flat.py`
(/tmp/living-room-flat/scene.xml), the demo street from
`cargo run --release --example export_mitsuba -- street /tmp/street-mi`
(/tmp/street-mi/scene.xml). Default: all three (those whose files exist).

variant: llvm_ad_rgb (default) or scalar_rgb. Timing: the scene is loaded and rendered
once untimed at the same spp (the LLVM variant traces and compiles its kernel then;
later renders with another seed reuse it), then each of `runs` renders (default 5) is
timed from `mi.render` to the image evaluated and the device synchronised; the median
is printed. Not part of the test suite: a benchmark compares speeds on one machine at
one time.
"""

import argparse
import os
import statistics
import time

import drjit as dr
import mitsuba as mi

ap = argparse.ArgumentParser()
ap.add_argument("--variant", default="llvm_ad_rgb")
ap.add_argument("--spp", type=int)
ap.add_argument("--runs", type=int, default=5)
ap.add_argument("sets", nargs="*")
args = ap.parse_args()
sets = args.sets or [
    s
    for s in ["cornell", "/tmp/living-room-flat/scene.xml", "/tmp/street-mi/scene.xml"]
    if s == "cornell" or os.path.exists(s)
]

mi.set_variant(args.variant)


def load(name):
    if name == "cornell":
        scene_dict = mi.cornell_box()
        film = scene_dict["sensor"]["film"]
        film["width"], film["height"] = 256, 256
        film["rfilter"] = {"type": "box"}
        scene_dict["integrator"] = {"type": "path", "max_depth": -1}
        return "cornell-box", mi.load_dict(scene_dict), args.spp or 64
    scene = mi.load_file(name)
    label = os.path.basename(os.path.dirname(os.path.abspath(name)))
    return label, scene, args.spp or scene.sensors()[0].sampler().sample_count()


for name in sets:
    label, scene, spp = load(name)
    w, h = scene.sensors()[0].film().size()
    dr.eval(mi.render(scene, spp=spp, seed=1000))
    dr.sync_thread()
    seconds = []
    for seed in range(args.runs):
        start = time.perf_counter()
        image = mi.render(scene, spp=spp, seed=seed)
        dr.eval(image)
        dr.sync_thread()
        seconds.append(time.perf_counter() - start)
    median = statistics.median(seconds)
    print(
        f"mitsuba {mi.__version__} {args.variant}, {label} {w}x{h} {spp}spp max_depth=-1, "
        f"median of {args.runs}: wall {median:.3f} s, {w * h * spp / median / 1e6:.3f} M samples/s",
        flush=True,
    )
