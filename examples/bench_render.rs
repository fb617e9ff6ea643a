//! Renderer benchmark: prints medians of repeated runs.
//!
//!     cargo run --release --example bench_render -- [--runs N] [--spp N] [--only SETS]
//!         [--living-room SCENE.yaml] [--build-triangles N] [--threads N] [--traversal]
//!         [--own-rays DIR]
//!
//! SETS is a comma-separated list of (default: all but `build`):
//! - `cornell`: the Cornell box at 256x256, 64 spp, unbounded depth: samples/s and rays/s,
//!   then traversal alone on random rays (as `--traversal` does for every set).
//! - `living-room`: a real interior, 131,807 triangles and a sky map, at its own
//!   resolution (320x180 from `tests/tools/living_room_flat.py`, whose output
//!   /tmp/living-room-flat/scene.yaml is the default), 16 spp.
//! - `street`: the demo set `facade run` uses (jobs/demo/street.yaml, 1.3M triangles, most
//!   of them in emissive lamp spheres) from shot sh010's camera, 320x180, 16 spp.
//! - `field`: a sphere field of over 1M triangles: BVH build time and memory, rays/s.
//! - `build`: BVH build time, its memory and the process's peak RSS for a set of
//!   `--build-triangles` triangles (default 1e7).
//!
//! `--spp` overrides every set's spp (fewer for instruction counts under callgrind).
//! `--threads` sets the render threads (default: all cores). On a noisy shared machine,
//! two builds compared each with `--threads 1`, run side by side at once and then
//! swapped, see the same interference.
//!
//! `--own-rays DIR` (built with `--features ray-log`): after each set's render, its own
//! bounce and shadow rays, recorded from one more render, written to DIR/SET.rays and
//! traced alone (closest hits and shadow rays apart, one thread and the render's);
//! `tests/tools/bench_mitsuba.py --rays DIR/SET.rays` traces the same rays in Embree.
//!
//! `--traversal`: after each set's render, closest-hit and shadow queries alone on 2^20
//! segments between random points of the set's bounding box, on the render's threads:
//! the BVH's cost without shading. `tests/tools/bench_mitsuba.py --traversal` times the
//! same queries in Mitsuba 3 (Embree), so the two traversals can be compared apart from
//! the rest of the renderers.
use facade::render::{self, Prepared, RenderSettings, RenderStats};
use facade::scene;
use facade::settings::{MaxDepth, Spp};
use std::path::Path;

#[path = "shared/street.rs"]
mod street;
use street::street_yaml;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn sphere_field_yaml(rows: usize, level: u32) -> String {
    let mut y = String::from(
        "materials:\n  ground: { diffuse: [0.5, 0.5, 0.5] }\n  ball: { diffuse: [0.7, 0.3, 0.2] }\nobjects:\n  - shape: rectangle\n    material: ground\n    transform: { scale: 50, rotate: { axis: [1, 0, 0], degrees: -90 } }\n",
    );
    for i in 0..rows {
        for j in 0..rows {
            y += &format!(
                "  - shape: sphere\n    subdivisions: {level}\n    material: ball\n    transform: {{ scale: 0.9, translate: [{}, 1, {}] }}\n",
                (i as f64 - rows as f64 / 2.0) * 2.2,
                -(j as f64) * 2.2
            );
        }
    }
    y += "sun: { direction: [1, 2, 1], irradiance: [3, 3, 3] }\nenvironment: { constant: [0.3, 0.4, 0.6] }\ncameras:\n  main: { position: [0, 6, 8], look_at: [0, 0, -4], fov: 60, resolution: [256, 256] }\n";
    y
}

fn arg<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::args().skip_while(|a| a != name).nth(1).map(|v| {
        v.parse()
            .unwrap_or_else(|_| panic!("{name}: bad value {v}"))
    })
}

fn main() {
    if arg::<String>("--own-rays").is_some() && !cfg!(feature = "ray-log") {
        eprintln!(
            "bench_render: --own-rays records the render's rays, which needs the ray-log feature: cargo run --release --example bench_render --features ray-log -- --own-rays DIR"
        );
        std::process::exit(2);
    }
    let runs: usize = arg("--runs").unwrap_or(5);
    let spp: Option<u32> = arg("--spp");
    let only: String = arg("--only").unwrap_or_else(|| "cornell,living-room,street,field".into());
    let sets: Vec<&str> = only.split(',').collect();
    if std::env::args().any(|a| a == "--cornell-only") {
        return bench_set("cornell-box", &cornell(), spp.unwrap_or(64), runs, true);
    }
    if sets.contains(&"cornell") {
        bench_set("cornell-box", &cornell(), spp.unwrap_or(64), runs, true);
    }
    if sets.contains(&"living-room") {
        let path: String =
            arg("--living-room").unwrap_or_else(|| "/tmp/living-room-flat/scene.yaml".into());
        match scene::load_file(Path::new(&path)) {
            Ok(s) => bench_set("living-room", &s, spp.unwrap_or(16), runs, false),
            Err(e) => println!(
                "living-room: can't load {path} ({e}); write it with python3 tests/tools/living_room_flat.py"
            ),
        }
    }
    if sets.contains(&"street") {
        let street = scene::load_str(&street_yaml(320, 180), Path::new("street.yaml")).unwrap();
        bench_set("street", &street, spp.unwrap_or(16), runs, false);
    }
    if sets.contains(&"field") {
        sphere_field(runs);
    }
    if sets.contains(&"build") {
        build_only(arg("--build-triangles").unwrap_or(10_000_000));
    }
}

fn cornell() -> scene::Scene {
    scene::load_file(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/cornell-box/scene.yaml"
    )))
    .unwrap()
}

/// Renders `scene`'s first camera `runs` times after a warm-up and prints the medians.
fn bench_set(name: &str, scene: &scene::Scene, spp: u32, runs: usize, traversal: bool) {
    let prepared = Prepared::new(scene, None).unwrap();
    let settings = RenderSettings {
        spp: Spp::new(spp).unwrap(),
        max_depth: MaxDepth::Unbounded,
        threads: arg("--threads").unwrap_or(0),
        ..Default::default()
    };
    let _warm = render::render(
        &prepared,
        &RenderSettings {
            spp: Spp::new(1).unwrap(),
            ..settings.clone()
        },
    )
    .unwrap();
    let mut all: Vec<RenderStats> = Vec::new();
    for _ in 0..runs {
        all.push(render::render(&prepared, &settings).unwrap().1);
    }
    let sps = median(all.iter().map(|s| s.samples_per_second()).collect());
    let rps = median(all.iter().map(|s| s.rays_per_second()).collect());
    let wall = median(all.iter().map(|s| s.wall_seconds).collect());
    let cpu = median(all.iter().map(|s| s.cpu_seconds).collect());
    // Below the thread count when threads wait (load imbalance, or a busy machine).
    let busy = median(all.iter().map(|s| s.cpu_seconds / s.wall_seconds).collect());
    let s = &all[0];
    let (w, h) = (s.resolution[0], s.resolution[1]);
    println!(
        "{name} {w}x{h} {spp}spp max_depth=-1, {} triangles, {} threads, median of {runs}:",
        prepared.geometry.triangle_count(),
        s.threads
    );
    println!(
        "  wall {wall:.3} s, CPU {cpu:.3} s (busy threads {busy:.2}), {:.3} M samples/s, {:.2} M rays/s ({:.2} rays/sample)",
        sps / 1e6,
        rps / 1e6,
        s.total_rays() as f64 / s.samples as f64
    );
    if traversal || std::env::args().any(|a| a == "--traversal") {
        traversal_only(&prepared.geometry, runs, s.threads);
    }
    if let Some(dir) = arg::<String>("--own-rays") {
        own_rays(name, &prepared, &settings, Path::new(&dir), runs, s.threads);
    }
}

/// `--own-rays DIR`: the set rendered once more on one thread with its bounce and shadow
/// rays recorded (`render::ray_log`), written to DIR/NAME.rays for
/// `tests/tools/bench_mitsuba.py --rays` (little-endian f32, nine a ray: 1 for a shadow
/// ray else 0, origin and direction in world space, tmin and tmax in world units), then
/// traced here again, closest hits and shadow rays apart, on one thread and on the
/// render's threads.
#[cfg(feature = "ray-log")]
fn own_rays(
    name: &str,
    prepared: &Prepared,
    settings: &RenderSettings,
    dir: &Path,
    runs: usize,
    threads: usize,
) {
    use facade::render::ray_log::{self, LoggedRay};
    use std::io::Write;
    let g = &prepared.geometry;
    ray_log::take();
    let one = RenderSettings {
        threads: 1,
        ..settings.clone()
    };
    render::render(prepared, &one).unwrap();
    let rays = ray_log::take();
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(format!("{name}.rays"));
    let tmp = dir.join(format!(".{name}.rays.tmp"));
    let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp).unwrap());
    for r in &rays {
        let o = r.origin.as_dvec3() / g.scale + g.origin;
        let world = |t: f32| (t as f64 / g.scale) as f32;
        let row = [
            r.shadow as u32 as f32,
            o.x as f32,
            o.y as f32,
            o.z as f32,
            r.dir.x,
            r.dir.y,
            r.dir.z,
            world(r.tmin),
            world(r.tmax),
        ];
        for v in row {
            f.write_all(&v.to_le_bytes()).unwrap();
        }
    }
    f.into_inner().unwrap().sync_all().unwrap();
    std::fs::rename(&tmp, &path).unwrap();
    let (shadow, closest): (Vec<LoggedRay>, Vec<LoggedRay>) = rays.iter().partition(|r| r.shadow);
    println!(
        "  own rays: {} closest-hit and {} shadow rays of one render written to {}",
        closest.len(),
        shadow.len(),
        path.display()
    );
    let mut thread_counts = vec![1];
    if threads > 1 {
        thread_counts.push(threads);
    }
    for t in thread_counts {
        let (closest_rate, hits) = queries_per_second(t, runs, &closest, |r| {
            g.intersect_from(r.origin, r.dir, r.tmin, r.tmax, r.from)
                .is_some()
        });
        let (shadow_rate, blocked) = queries_per_second(t, runs, &shadow, |r| {
            g.occluded_from(r.origin, r.dir, r.tmax, r.from)
        });
        println!(
            "  own rays, {t} threads: closest hit {:.2} M rays/s ({:.1}% hit), shadow {:.2} M rays/s ({:.1}% blocked)",
            closest_rate / 1e6,
            100.0 * hits as f64 / closest.len().max(1) as f64,
            shadow_rate / 1e6,
            100.0 * blocked as f64 / shadow.len().max(1) as f64,
        );
    }
}

#[cfg(not(feature = "ray-log"))]
fn own_rays(_: &str, _: &Prepared, _: &RenderSettings, _: &Path, _: usize, _: usize) {
    unreachable!("main refuses --own-rays without the ray-log feature")
}

/// Peak resident set size of this process (Linux), in bytes.
fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// BVH build of `triangles` triangles (spheres of 20 * 4^8 triangles on a grid).
fn build_only(triangles: usize) {
    let per = 20 * 4usize.pow(8);
    let count = triangles.div_ceil(per);
    let rows = (count as f64).sqrt().ceil() as usize;
    let mut y = String::from("materials:\n  ball: { diffuse: [0.7, 0.3, 0.2] }\nobjects:\n");
    for k in 0..count {
        y += &format!(
            "  - {{ shape: sphere, subdivisions: 8, material: ball, transform: {{ scale: 0.9, translate: [{}, 1, {}] }} }}\n",
            (k % rows) as f64 * 2.2,
            -((k / rows) as f64) * 2.2
        );
    }
    y += "cameras:\n  main: { position: [0, 6, 8], look_at: [0, 0, -4], fov: 60, resolution: [64, 64] }\n";
    let set = scene::load_str(&y, Path::new("build.yaml")).unwrap();
    let rss_scene = peak_rss().unwrap_or(0);
    let p = Prepared::new(&set, None).unwrap();
    let g = &p.geometry;
    println!(
        "BVH build, {} triangles: {:.2} s ({:.2} M tris/s), BVH + triangle data {:.0} MiB ({:.0} bytes/triangle); peak RSS {:.0} MiB (scene alone {:.0} MiB)",
        g.triangle_count(),
        g.build_seconds,
        g.triangle_count() as f64 / g.build_seconds / 1e6,
        g.memory_bytes() as f64 / 1048576.0,
        g.memory_bytes() as f64 / g.triangle_count() as f64,
        peak_rss().unwrap_or(0) as f64 / 1048576.0,
        rss_scene as f64 / 1048576.0
    );
}

fn sphere_field(runs: usize) {
    let yaml = sphere_field_yaml(4, 6);
    let field = scene::load_str(&yaml, Path::new("sphere-field.yaml")).unwrap();
    let mut builds = Vec::new();
    let mut field_rps = Vec::new();
    let mut mem = 0;
    let mut tris = 0;
    for _ in 0..runs.min(3) {
        let p = Prepared::new(&field, None).unwrap();
        builds.push(p.geometry.build_seconds);
        mem = p.geometry.memory_bytes();
        tris = p.geometry.triangle_count();
        let (_, st) = render::render(
            &p,
            &RenderSettings {
                spp: Spp::new(8).unwrap(),
                max_depth: MaxDepth::Unbounded,
                ..Default::default()
            },
        )
        .unwrap();
        field_rps.push(st.rays_per_second());
    }
    println!(
        "sphere field ({tris} triangles), median of {}:",
        builds.len()
    );
    println!(
        "  BVH build {:.3} s ({:.2} M tris/s), {:.1} MiB; render 256x256 8spp: {:.2} M rays/s",
        median(builds.clone()),
        tris as f64 / median(builds) / 1e6,
        mem as f64 / 1048576.0,
        median(field_rps) / 1e6
    );
}

/// Closest-hit and shadow queries alone, on segments between random points of the set's
/// bounding box (so the renderer's shading cost is left out): what the BVH traversal and
/// triangle tests cost per ray, on `threads` threads. Shadow rays end at the segment's
/// far point.
fn traversal_only(g: &facade::render::geometry::Geometry, runs: usize, threads: usize) {
    use facade::render::sampler::Rng;
    use glam::Vec3A;
    let (mut lo, mut hi) = (Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY));
    for i in 0..g.triangle_count() as u32 {
        for v in g.vertices(i) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    let mut rng = Rng::for_sample(0, 0, 0, 7);
    let mut point = || lo + (hi - lo) * Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
    let n = 1 << 20;
    let rays: Vec<(Vec3A, Vec3A, f32)> = (0..n)
        .map(|_| {
            let (a, b) = (point(), point());
            let d = b - a;
            (a, d.normalize(), d.length())
        })
        .collect();
    let (closest, hits) = queries_per_second(threads, runs, &rays, |(o, d, _)| {
        g.intersect(*o, *d, 0.0, f32::INFINITY).is_some()
    });
    let (shadow, blocked) = queries_per_second(threads, runs, &rays, |(o, d, len)| {
        g.occluded_from(*o, *d, *len, u32::MAX)
    });
    println!(
        "  traversal only, {threads} threads, {n} segments between random points of the box: closest hit {:.2} M rays/s ({:.1}% hit), shadow {:.2} M rays/s ({:.1}% blocked)",
        closest / 1e6,
        100.0 * hits as f64 / n as f64,
        shadow / 1e6,
        100.0 * blocked as f64 / n as f64,
    );
}

/// The median rate over `runs` of `query` on every ray (on `threads` threads), and on how
/// many rays it answered true.
fn queries_per_second<T: Sync>(
    threads: usize,
    runs: usize,
    rays: &[T],
    query: impl Fn(&T) -> bool + Sync,
) -> (f64, usize) {
    use rayon::prelude::*;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let (mut rates, mut count) = (Vec::new(), 0);
    pool.install(|| {
        for _ in 0..runs {
            let start = std::time::Instant::now();
            count = rays
                .par_iter()
                .with_min_len(4096)
                .filter(|r| query(r))
                .count();
            rates.push(rays.len() as f64 / start.elapsed().as_secs_f64());
        }
    });
    (median(rates), count)
}
