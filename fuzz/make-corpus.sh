#!/usr/bin/env bash
# Rebuilds the seed corpus (fuzz/corpus/<target>/) from the repository's own files and
# from what a release build of facade writes: a Facade baked from the Cornell box and a
# cache run of two small sequences that between them make every task kind. Needs
# `cargo build --release` first. Seeds are named after what they are; the whole corpus
# stays small (the fuzzer grows its own copy, see fuzz/README.md).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/facade
test -x "$bin" || { echo "build facade first: cargo build --release" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
corpus=fuzz/corpus
rm -rf "$corpus"
for t in scene_yaml sequence_yaml obj exr facade_mesh asset entry_manifest task_spec stored_scene; do
    mkdir -p "$corpus/$t"
done

# --- Facades and a cache --------------------------------------------------------------
"$bin" bake examples/cornell-box/scene.yaml --at 0,0,0 --res 8 --spp 1 --mesh uniform:2 \
    --out "$work/uniform" >/dev/null
"$bin" bake examples/cornell-box/scene.yaml --at 0.2,0.1,0 --res 8 --spp 1 --tiles 2 \
    --mesh adaptive:0.05 --discontinuity cut --out "$work/adaptive" >/dev/null
"$bin" render examples/cornell-box/scene.yaml --spp 1 --tile 0,0,4,3 --half \
    --aov albedo,normal --out "$work/half-aov.exr" >/dev/null

mkdir -p "$work/seq"
cat >"$work/seq/set.yaml" <<'EOF'
# A tiny set: a floor, a box and a light.
materials:
  grey: { diffuse: [0.6, 0.6, 0.6] }
objects:
  - { name: floor, shape: rectangle, material: grey, transform: { scale: 4, rotate: { axis: [1, 0, 0], degrees: -90 } } }
  - { name: box, shape: cube, material: grey, transform: { scale: 0.5, translate: [0, 0.5, -2] } }
  - { name: lamp, shape: rectangle, emission: [5, 5, 5], transform: { scale: 0.5, rotate: { axis: [1, 0, 0], degrees: 90 }, translate: [0, 3, -2] } }
environment: { constant: [0.1, 0.1, 0.2] }
EOF
cat >"$work/seq/kinds.yaml" <<'EOF'
# Every task kind, small: an explicit Facade, an automatic one with selection, a
# two-point sweep, rendered frames.
sequence: kinds
set: set.yaml
resolution: [16, 10]
spp: 2
frames: { render: true, chunk: 2 }
select_facades: true
facades:
  - { name: f1, at: [0, 1, 0], resolution: 8, tiles: 2, spp: 1, mesh: adaptive:0.05, discontinuity: keep }
shots:
  - name: sh010
    frames: [1, 3]
    camera: { position: [0, 1, 0], look_at: [0, 0.5, -2], fov: 50 }
    foreground:
      materials:
        clay: { diffuse: [0.7, 0.6, 0.5] }
      objects:
        - { shape: sphere, subdivisions: 1, material: clay, transform: { scale: 0.2, translate: [0.3, 0.4, -1.5] } }
    facade: f1
    mode: lighting
    validate: { frames: [first, last], resolution_scale: 0.5, spp: 2, max_spp: 4, error_budget: 0.5 }
  - name: sh020
    frames: [1, 2]
    camera:
      keys:
        - { frame: 1, position: [0, 1, 0.5], look_at: [0, 0.5, -2], fov: 40 }
        - { frame: 2, position: [0.01, 1, 0.5], look_at: [0, 0.5, -2], fov: 40 }
    facade: auto
    mode: visible
    validate: { frames: [middle], resolution_scale: 0.5, spp: 2, max_spp: 4, error_budget: 0.5 }
sweep:
  shots: [sh010]
  axes:
    mesh: [uniform:2, adaptive:0.05]
    render_spp: [4]
EOF
cat >"$work/seq/tiny.yaml" <<'EOF'
sequence: tiny
set: set.yaml
resolution: [32, 18]
spp: 4
select_facades: false
facades:
  - { name: f1, at: [0, 1, 0], resolution: 8, tiles: 1, spp: 1, mesh: uniform:2, discontinuity: cut }
shots:
  - name: sh010
    frames: [1, 2]
    camera: { position: [0, 1, 0], look_at: [0, 0.5, -2], fov: 50 }
    facade: f1
    mode: visible
    validate: { frames: [first], resolution_scale: 0.5, spp: 2, max_spp: 4, error_budget: 0.5 }
EOF
"$bin" run "$work/seq/kinds.yaml" --output "$work/out" --cache "$work/cache" >/dev/null 2>&1
cache="$work/cache"

# --- scene_yaml -----------------------------------------------------------------------
# Relative paths resolve in the fixture folder of src/fuzzing.rs: mesh.obj, env.exr and
# the asset facade/ are there.
cp examples/cornell-box/scene.yaml "$corpus/scene_yaml/cornell-box.yaml"
cp jobs/demo/street.yaml "$corpus/scene_yaml/street.yaml"
cp "$work/seq/set.yaml" "$corpus/scene_yaml/tiny-set.yaml"
cat >"$corpus/scene_yaml/obj-envmap-sun.yaml" <<'EOF'
materials:
  clay: { diffuse: [0.7, 0.6, 0.5], two_sided: true }
  dark: { diffuse: [0.05, 0.05, 0.05] }
objects:
  - { name: mesh, shape: obj, file: mesh.obj, material: clay, transform: { matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -2]] } }
  - { shape: sphere, subdivisions: 1, material: dark, flip_normals: true, transform: { scale: [1, 2, 3], rotate: [{ axis: [0, 1, 0], degrees: 30 }, { axis: [1, 0, 0], degrees: 10 }], translate: [0, 1, 0] } }
  - { shape: rectangle, emission: [4, 4, 3], transform: { matrix: [[-1, 0, 0, 0], [0, 1, 0, 2], [0, 0, -1, 0], [0, 0, 0, 1]] } }
cameras:
  main: { to_world: [[-1, 0, 0, 0], [0, 1, 0, 1], [0, 0, -1, 4], [0, 0, 0, 1]], fov: 40, fov_axis: smaller, resolution: [64, 32], near: 0.1, far: 100 }
  side: { position: [3, 1, 0], look_at: [0, 0, 0], up: [0, 1, 0], fov: 30, fov_axis: y, resolution: [8, 8] }
environment: { map: env.exr, scale: 2, transform: { rotate: { axis: [0, 1, 0], degrees: 90 } } }
sun: { direction: [1, 2, 3], irradiance: [3, 3, 3], angular_diameter: 1 }
EOF
cat >"$corpus/scene_yaml/facade-visible.yaml" <<'EOF'
# A foreground in front of a baked Facade (the fixture's facade/).
materials:
  coat: { diffuse: [0.6, 0.15, 0.12] }
objects:
  - { name: hero, shape: cube, material: coat, transform: { scale: [0.3, 0.5, 0.3], rotate: { axis: [0, 1, 0], degrees: 30 }, translate: [0.5, 0.5, -1] } }
cameras:
  cam: { position: [0, 1, 0], look_at: [0, 1, -1], fov: 60, resolution: [16, 9] }
facade: { asset: facade, mode: visible }
sun: { direction: [0, 1, 0], radiance: [10, 10, 10] }
EOF

# --- sequence_yaml --------------------------------------------------------------------
# Sets resolve in the fixture folder too (set.yaml, cornell.yaml, street.yaml).
cp jobs/demo/sequence.yaml "$corpus/sequence_yaml/demo.yaml"
for f in jobs/examples/*.yaml; do
    case $f in */cornell.yaml) continue ;; esac
    cp "$f" "$corpus/sequence_yaml/$(basename "$f")"
done
cp "$work/seq/kinds.yaml" "$corpus/sequence_yaml/kinds.yaml"
cp "$work/seq/tiny.yaml" "$corpus/sequence_yaml/tiny.yaml"

# --- obj ------------------------------------------------------------------------------
cp "$work/uniform/facade.obj" "$corpus/obj/facade.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' >"$corpus/obj/triangle.obj"
cat >"$corpus/obj/groups-negative-indices.obj" <<'EOF'
# two groups, a polygon, normals, texture coordinates, relative indices
mtllib ignored.mtl
o first
v -1 -1 0
v 1 -1 0
v 1 1 0
v -1 1 0
v 0 2 0.5
vt 0 0
vt 1 0
vt 1 1
vn 0 0 1
usemtl x
f 1/1/1 2/2/1 3/3/1 5 4
g second
v 0 0 1
v 1 0 1
v 0 1 1
f -3 -2 -1
s off
l 1 2
EOF

# --- exr ------------------------------------------------------------------------------
one() { find "$cache/entries" -path "*/out/$1" | sort | head -1; }
cp "$(one tile.exr)" "$corpus/exr/capture-tile.exr"
cp "$(one face.exr)" "$corpus/exr/face.exr"
cp "$(one image.exr)" "$corpus/exr/validation-image.exr"
cp "$(one mask.exr)" "$corpus/exr/mask.exr"
cp "$(one sh010.0001.exr)" "$corpus/exr/frame.exr"
cp "$work/uniform/corners_px.exr" "$corpus/exr/corners.exr"
cp "$work/half-aov.exr" "$corpus/exr/half-aov-tile.exr"

# --- facade_mesh ----------------------------------------------------------------------
cp "$work/uniform/facade.mesh" "$corpus/facade_mesh/uniform.mesh"
cp "$work/adaptive/facade.mesh" "$corpus/facade_mesh/adaptive.mesh"
cp "$(find "$cache/entries" -path "*/out/mesh.bin" | xargs ls -S | tail -1)" "$corpus/facade_mesh/one-face.mesh"

# --- asset ----------------------------------------------------------------------------
# The packed form of src/fuzzing.rs (`pack_asset`): per file, the separator, its name, a
# newline and its bytes, files sorted by name.
pack() {
    python3 - "$1" "$2" <<'EOF'
import os, sys
src, dst = sys.argv[1], sys.argv[2]
out = bytearray()
for name in sorted(os.listdir(src)):
    p = os.path.join(src, name)
    if os.path.isfile(p):
        out += b"\n--facade-fuzz-file: " + name.encode() + b"\n" + open(p, "rb").read()
open(dst, "wb").write(out)
EOF
}
pack "$work/uniform" "$corpus/asset/uniform.asset"
pack "$work/adaptive" "$corpus/asset/adaptive.asset"

# --- entry_manifest and task_spec: one of each task kind (the smallest) -----------------
# Without the cache's seal (its last field, the SHA-256 of the rest): the targets seal
# what they are given, so that mutations reach the parser (src/fuzzing.rs).
unseal() {
    python3 - "$1" "$2" <<'EOF'
import re, sys
text = open(sys.argv[1], "rb").read()
body, n = re.subn(rb',\n  "sha256": "[0-9a-f]{64}"\n}$', b"\n}", text)
assert n == 1, sys.argv[1] + ": not sealed as expected"
open(sys.argv[2], "wb").write(body)
EOF
}
for kind in capture_tile assemble_face mesh_face facade_asset facade_select \
    validation_render frame_chunk shot_metrics report; do
    m=$(grep -l "\"kind\": \"$kind\"" "$cache"/entries/*/manifest.json | xargs ls -S | tail -1)
    unseal "$m" "$corpus/entry_manifest/$kind.json"
    s=$(grep -l "^    \"kind\": \"$kind\"" "$cache"/specs/*.json | xargs ls -S | tail -1)
    unseal "$s" "$corpus/task_spec/$kind.json"
done

# --- stored_scene ---------------------------------------------------------------------
i=0
for s in $(ls -S "$cache"/scenes/*.scene); do
    cp "$s" "$corpus/stored_scene/scene-$i.scene"
    i=$((i + 1))
done

du -sh "$corpus"
for d in "$corpus"/*; do echo "$(basename "$d"): $(ls "$d" | wc -l) files, $(du -sk "$d" | cut -f1) KiB"; done
