"""Mitsuba 3's side of the renderer benchmark: the same Cornell box, resolution, filter,
depth and spp as `cargo run --release --example bench_render`, timed warm.

    pip install mitsuba==3.9.1 && apt-get install libllvm19   # llvm_* variants need it
    python3 tests/tools/bench_mitsuba.py [variant] [spp] [runs]

variant: llvm_ad_rgb (default) or scalar_rgb. Prints the median of `runs` renders
(default 5) after one warm-up render (the LLVM variant compiles its kernel then).
Not part of the test suite: a benchmark compares speeds on one machine at one time.
"""

import statistics
import sys
import time

import drjit as dr
import mitsuba as mi

variant = sys.argv[1] if len(sys.argv) > 1 else "llvm_ad_rgb"
spp = int(sys.argv[2]) if len(sys.argv) > 2 else 64
runs = int(sys.argv[3]) if len(sys.argv) > 3 else 5

mi.set_variant(variant)
scene_dict = mi.cornell_box()
film = scene_dict["sensor"]["film"]
film["width"], film["height"] = 256, 256
film["rfilter"] = {"type": "box"}
scene_dict["integrator"] = {"type": "path", "max_depth": -1}
scene = mi.load_dict(scene_dict)

dr.eval(mi.render(scene, spp=4))
seconds = []
for seed in range(runs):
    start = time.perf_counter()
    image = mi.render(scene, spp=spp, seed=seed)
    dr.eval(image)
    dr.sync_thread()
    seconds.append(time.perf_counter() - start)
median = statistics.median(seconds)
print(
    f"mitsuba {mi.__version__} {variant}, cornell-box 256x256 {spp}spp max_depth=-1, "
    f"median of {runs}: wall {median:.3f} s, {256 * 256 * spp / median / 1e6:.3f} M samples/s"
)
