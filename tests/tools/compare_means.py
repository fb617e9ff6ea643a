"""Is facade's image mean Mitsuba 3's? Renders a scene N times with each renderer, with
independent seeds, and prints both means per channel with their standard errors (from the
seed-to-seed spread: no assumption that pixels are independent) and the difference in
standard errors of the difference.

One Mitsuba image is not enough to decide that a mean is "a little below": a single
reference carries its own noise, and its three channels come from the same paths, so they
err together. This is how docs/accuracy.md answers issue 12's bias question.

    pip install mitsuba==3.9.1 numpy   # llvm_* variants: apt-get install libllvm19
    cargo build --release
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        python3 tests/tools/compare_means.py SCENE.yaml SCENE.xml [--spp 64] [--seeds 16]
            [--max-depth -1] [--facade target/release/facade] [--keep DIR]

SCENE.yaml and SCENE.xml must describe the same scene (tests/tools/living_room_flat.py
writes such a pair; `cargo run --release --example export_mitsuba` writes the street's).
The Mitsuba file's integrator, film and sensor are used, with its max_depth replaced by
--max-depth.
"""

import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so")
import mitsuba as mi  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("yaml")
ap.add_argument("xml")
ap.add_argument("--spp", type=int, default=64)
ap.add_argument("--seeds", type=int, default=16)
ap.add_argument("--max-depth", type=int, default=-1)
ap.add_argument("--facade", default=os.path.join(REPO, "target/release/facade"))
ap.add_argument("--keep", help="write every render here (default: a temporary directory)")
args = ap.parse_args()
if args.seeds < 2:
    sys.exit("--seeds: at least 2, for a standard error")
if not os.path.exists(args.facade):
    sys.exit(f"{args.facade}: not built (cargo build --release)")

mi.set_variant("llvm_ad_rgb")
out = args.keep or tempfile.mkdtemp(prefix="compare-means-")
os.makedirs(out, exist_ok=True)


def mean_rgb(path):
    return np.array(mi.Bitmap(path), dtype=np.float64)[..., :3].reshape(-1, 3).mean(axis=0)


ours = []
for seed in range(1, args.seeds + 1):
    exr = os.path.join(out, f"facade_{seed}.exr")
    cmd = [args.facade, "render", args.yaml, "--spp", str(args.spp), "--seed", str(seed),
           "--max-depth", str(args.max_depth), "--out", exr]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    ours.append(mean_rgb(exr))
    print(f"facade  seed {seed}: {ours[-1]}", flush=True)

scene = mi.load_file(args.xml)
integrator = mi.load_dict({"type": "path", "max_depth": args.max_depth})
theirs = []
for seed in range(1, args.seeds + 1):
    # Seeds far from facade's, though the two generators share nothing anyway.
    img = np.array(mi.render(scene, integrator=integrator, spp=args.spp, seed=1000 + seed))
    theirs.append(img[..., :3].astype(np.float64).reshape(-1, 3).mean(axis=0))
    print(f"mitsuba seed {seed}: {theirs[-1]}", flush=True)

ours, theirs = np.array(ours), np.array(theirs)
n = args.seeds
m_o, m_t = ours.mean(axis=0), theirs.mean(axis=0)
se_o, se_t = ours.std(axis=0, ddof=1) / np.sqrt(n), theirs.std(axis=0, ddof=1) / np.sqrt(n)
se_d = np.sqrt(se_o**2 + se_t**2)
print(f"\n{n} seeds x {args.spp} spp each, max_depth {args.max_depth}:")
for c, name in enumerate("RGB"):
    d = m_o[c] - m_t[c]
    print(
        f"  {name}: facade {m_o[c]:.6f} +- {se_o[c]:.1e}, mitsuba {m_t[c]:.6f} +- {se_t[c]:.1e}; "
        f"difference {100 * d / m_t[c]:+.3f}% +- {100 * se_d[c] / m_t[c]:.3f}% ({d / se_d[c]:+.1f} standard errors)"
    )
print("  (the three channels come from the same paths: their differences are not independent)")
