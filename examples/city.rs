//! Writes a procedural city (`facade::city`, issue 14) as a scene file and OBJ meshes,
//! then loads it back and prints what it holds and what its BVH costs:
//!
//!     cargo run --release --example city -- [--triangles N] [--emitters N] [--seed N] [--out DIR]
//!
//! Defaults: 1e5 triangles, 1e3 emitters, seed 1, ./city/. N may be written 1e6.
//! `facade render DIR/scene.yaml --camera street --spp 16 --out city.exr` renders it.

use facade::city::{City, CityParams};
use facade::render::Prepared;
use std::path::PathBuf;
use std::time::Instant;

fn arg(name: &str) -> Option<String> {
    std::env::args().skip_while(|a| a != name).nth(1)
}

fn count(name: &str, default: u64) -> u64 {
    arg(name).map_or(default, |v| {
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x >= 1.0 && *x <= 1e9)
            .unwrap_or_else(|| panic!("{name} {v}: expected a count from 1 to 1e9")) as u64
    })
}

fn main() {
    let params = CityParams {
        seed: count("--seed", 1),
        triangles: count("--triangles", 100_000),
        emitters: count("--emitters", 1_000),
    };
    let out = PathBuf::from(arg("--out").unwrap_or_else(|| "city".into()));
    let t = Instant::now();
    let city = City::generate(params);
    let generate_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    city.write(&out).expect("the city can be written");
    let write_s = t.elapsed().as_secs_f64();
    let [ex, ez] = city.extent();
    println!(
        "city seed {}: {} blocks ({ex:.0} x {ez:.0} m), {} triangles, {} emitters (asked {} and {}); generated in {generate_s:.2} s, written to {} in {write_s:.2} s",
        params.seed,
        city.blocks,
        city.triangles(),
        city.emitters,
        params.triangles,
        params.emitters,
        out.display()
    );
    let t = Instant::now();
    let scene = facade::scene::load_file(&out.join("scene.yaml")).expect("the city loads");
    let load_s = t.elapsed().as_secs_f64();
    let prepared = Prepared::new(&scene, None).expect("the city prepares");
    let g = &prepared.geometry;
    println!(
        "loaded in {load_s:.2} s: {} triangles; BVH built in {:.2} s, {:.1} MiB (BVH and triangle data)",
        g.triangle_count(),
        g.build_seconds,
        g.memory_bytes() as f64 / 1048576.0
    );
}
