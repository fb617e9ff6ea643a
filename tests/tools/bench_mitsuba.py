"""Mitsuba 3's side of the renderer benchmark (`cargo run --release --example bench_render`):
the same sets, resolution, filter, depth and spp, render time only.

    pip install mitsuba==3.9.1 && apt-get install libllvm19   # llvm_* variants need it
    export DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so
    python3 tests/tools/bench_mitsuba.py [--variant V] [--spp N] [--runs N] [--traversal] [SET ...]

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

`--traversal`: after each render, closest-hit (`ray_intersect_preliminary`) and shadow
(`ray_test`) queries alone on 2^20 segments between uniform random points of the scene's
bounding box, shadow rays ending at the far point, on all of Dr.Jit's threads: what
`bench_render --traversal` times for facade (the same distribution of rays, another
draw of it; the hit and blocked fractions printed by both should agree to about 0.1%).
Mitsuba's queries run in Embree.

`--rays FILE` (with one SET, the scene the rays were recorded in): instead of rendering,
the rays `bench_render --own-rays` recorded from facade's render of that set, traced here
in the order recorded, closest hits and shadow rays apart: traversal alone, on the rays a
path tracer casts. `--threads N` sets Dr.Jit's threads (default: all cores).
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
ap.add_argument("--traversal", action="store_true")
ap.add_argument("--rays")
ap.add_argument("--threads", type=int)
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


def traversal_only(scene, runs):
    n = 1 << 20
    bbox = scene.bbox()
    rng = mi.PCG32(size=n, initstate=dr.arange(mi.UInt64, n))
    extent = bbox.max - bbox.min

    def point():
        u = mi.Vector3f(rng.next_float32(), rng.next_float32(), rng.next_float32())
        return bbox.min + extent * u

    a, b = point(), point()
    d = b - a
    length = dr.norm(d)
    origin, direction = a, d / length
    dr.eval(origin, direction, length)

    def timed(query):
        seconds, count = [], 0
        for _ in range(runs + 1):
            start = time.perf_counter()
            found = query()
            dr.eval(found)
            dr.sync_thread()
            seconds.append(time.perf_counter() - start)
            count = dr.count(found)[0]
        # The first run traces and compiles the kernel.
        return n / statistics.median(seconds[1:]) / 1e6, 100.0 * count / n

    closest, hit = timed(
        lambda: scene.ray_intersect_preliminary(mi.Ray3f(origin, direction)).is_valid()
    )

    def shadow_query():
        ray = mi.Ray3f(origin, direction)
        ray.maxt = length
        return scene.ray_test(ray)

    shadow, blocked = timed(shadow_query)
    print(
        f"  traversal only, {dr.thread_count()} threads, {n} segments between random points "
        f"of the box: closest hit {closest:.2f} M rays/s ({hit:.1f}% hit), shadow "
        f"{shadow:.2f} M rays/s ({blocked:.1f}% blocked)",
        flush=True,
    )


def own_rays(scene, path, runs):
    import numpy as np

    rays = np.fromfile(path, dtype="<f4").reshape(-1, 9)
    for kind, what in ((0.0, "closest hit"), (1.0, "shadow")):
        r = rays[rays[:, 0] == kind]
        origin = mi.Point3f(r[:, 1], r[:, 2], r[:, 3])
        direction = mi.Vector3f(r[:, 4], r[:, 5], r[:, 6])
        # Column 7, tmin, is left out: Mitsuba's rays start at 0, as every recorded bounce
        # and shadow ray does (camera rays, which start at the near plane, are not recorded).
        maxt = mi.Float(np.where(np.isfinite(r[:, 8]), r[:, 8], np.float32(3.4e38)))
        dr.eval(origin, direction, maxt)
        seconds, count = [], 0
        for _ in range(runs + 1):
            start = time.perf_counter()
            ray = mi.Ray3f(origin, direction)
            ray.maxt = maxt
            if kind == 0.0:
                found = scene.ray_intersect_preliminary(ray).is_valid()
            else:
                found = scene.ray_test(ray)
            dr.eval(found)
            dr.sync_thread()
            seconds.append(time.perf_counter() - start)
            count = dr.count(found)[0]
        # The first run traces and compiles the kernel.
        rate = len(r) / statistics.median(seconds[1:]) / 1e6
        print(
            f"  own rays, {dr.thread_count()} threads: {what} {rate:.2f} M rays/s "
            f"({100.0 * count / max(len(r), 1):.1f}% {'hit' if kind == 0.0 else 'blocked'}), "
            f"{len(r)} rays from {path}",
            flush=True,
        )


if args.rays:
    if len(sets) != 1:
        raise SystemExit("bench_mitsuba: --rays needs exactly one SET, the scene they were recorded in")
    scene = load(sets[0])[1]
    # Set after loading: set before, the scene's Embree build never finished (Mitsuba 3.9.1).
    if args.threads:
        dr.set_thread_count(args.threads)
    own_rays(scene, args.rays, args.runs)
    raise SystemExit(0)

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
    if args.traversal:
        traversal_only(scene, args.runs)
