//! The Facade's cost against set size (issue 14): for procedural cities of 1e4 to 1e7
//! triangles and 1e2 to 1e5 emitters, what one frame of a foreground costs to reach a
//! fixed relMSE with the full set and with a Facade of it, and what each holds in memory.
//!
//!     cargo run --release --example set_size_curve -- --quick      # up to 1e6 triangles
//!     cargo run --release --example set_size_curve                 # up to 1e7 (an hour)
//!
//! Flags: `--target E` (relMSE to reach, default 0.01), `--res N` (frame side, default
//! 64), `--face-res N` (Facade face resolution, default 64), `--sizes T:L,T:L,...`
//! (triangles:emitters), `--svg PATH` (the log-log plot), `--work DIR` (where the cities
//! and Facades are written, default target/set-size-curve), `--power` (pick lights by
//! power instead of the light tree, for the full set and the bake alike), `--from-csv
//! FILE` (repeatable: read earlier runs' output instead of measuring, and print the
//! table and draw the plot of all of them, costed at this run's `--target` and
//! `--frame`).
//!
//! The CSV goes to stdout, progress to stderr. Per city:
//! - The foreground: a diffuse sphere (radius 1 m, albedo 0.8) on the street between the
//!   first two blocks, next to their street lamps; the camera 6 m away sees it and the
//!   street behind. relMSE is measured on the pixels the sphere covers fully.
//! - The reference: the full set at `REFERENCE_SPP`, in two halves (plus a third stream
//!   for the relMSE denominator, src/estimate.rs says why).
//! - Noise per sample, `v`: from two independent renders at `NOISE_SPP` (estimate.rs's
//!   half-difference), times the spp. At n spp a render's relMSE is `v / n`, plus the
//!   Facade's squared bias `b` (the upper end of its 95% interval against the reference).
//! - Cost to the target `e`: the frame's BVH build (a farm frame loads its set) plus
//!   `n * core_s_per_spp`, with `n = v / e` for the full set and `n = v / (e - b)` for the
//!   Facade (whole samples, at least one); `inf` where `e <= b` (no spp gets there). The
//!   samples' cost is measured on the `--res` crop around the foreground and projected
//!   to a `--frame` of production size (default 1920x1080) by its pixel count, as the
//!   report projects to production settings (docs/measurement.md); the BVH build is not
//!   scaled. Measured at 64x64, a frame's build would otherwise dwarf its samples.
//! - Memory per frame: the BVH (nodes and triangle data), the lights' sampling data and
//!   the textures (the Facade's radiance faces) the render holds.
//! - The Facade's build: the capture and meshing CPU seconds, once per Facade (it serves
//!   every frame and every shot at that capture point).

use facade::city::{City, CityParams};
use facade::estimate::{self, Halves};
use facade::facade::bake::{self, BakeSettings};
use facade::render::{self, Image, Prepared, RenderSettings, RenderStats};
use facade::scene::{self, Scene};
use facade::settings::{
    CaptureSettings, Discontinuity, FacadeSettings, MaxDepth, MeshMode, MeshSettings, Spp,
};
use glam::DVec3;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

const REFERENCE_SPP: u32 = 2048;
const NOISE_SPP: u32 = 32;
const CAPTURE_SPP: u32 = 64;
/// The foreground's centre and the capture point: mid-street between blocks 0 and 1
/// (every city has them), beside block 1's west lamps.
const AT: [f64; 3] = [90.0, 1.0, 40.0];

struct Args {
    sizes: Vec<(u64, u64)>,
    target: f64,
    /// The production frame the costs are projected to, pixels.
    frame: [u32; 2],
    res: u32,
    face_res: u32,
    svg: PathBuf,
    work: PathBuf,
    power: bool,
    /// Earlier runs' CSV output, read back instead of measuring.
    from_csv: Vec<PathBuf>,
}

fn parse_args() -> Args {
    let diagonal = |top: u64| -> Vec<(u64, u64)> {
        let mut v = vec![(10_000, 100), (100_000, 1_000), (1_000_000, 10_000)];
        // Lights at a fixed set size: 1e6 triangles, 1e2 to 1e5 emitters.
        v.extend([(1_000_000, 100), (1_000_000, 1_000), (1_000_000, 100_000)]);
        if top >= 10_000_000 {
            v.push((10_000_000, 100_000));
        }
        v
    };
    let mut a = Args {
        sizes: diagonal(10_000_000),
        target: 0.01,
        frame: [1920, 1080],
        res: 64,
        face_res: 64,
        svg: PathBuf::from("target/set-size-curve/curve.svg"),
        work: PathBuf::from("target/set-size-curve"),
        power: false,
        from_csv: Vec::new(),
    };
    let mut it = std::env::args().skip(1);
    let value = |it: &mut dyn Iterator<Item = String>, flag: &str| {
        it.next()
            .unwrap_or_else(|| usage(&format!("{flag} needs a value")))
    };
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--quick" => a.sizes = diagonal(1_000_000),
            "--target" => a.target = number(&value(&mut it, &flag), &flag),
            "--frame" => {
                let v = value(&mut it, &flag);
                let (w, h) = v
                    .split_once(',')
                    .unwrap_or_else(|| usage("--frame takes W,H"));
                a.frame = [number(w, "--frame"), number(h, "--frame")];
            }
            "--res" => a.res = number(&value(&mut it, &flag), &flag),
            "--face-res" => a.face_res = number(&value(&mut it, &flag), &flag),
            "--svg" => a.svg = PathBuf::from(value(&mut it, &flag)),
            "--work" => a.work = PathBuf::from(value(&mut it, &flag)),
            "--power" => a.power = true,
            "--from-csv" => a.from_csv.push(PathBuf::from(value(&mut it, &flag))),
            "--sizes" => {
                a.sizes = value(&mut it, &flag)
                    .split(',')
                    .map(|pair| {
                        let (t, l) = pair
                            .split_once(':')
                            .unwrap_or_else(|| usage("--sizes takes TRIANGLES:EMITTERS,..."));
                        (number(t, "--sizes"), number(l, "--sizes"))
                    })
                    .collect()
            }
            "-h" | "--help" => usage(""),
            other => usage(&format!("unknown flag {other}")),
        }
    }
    if a.target.is_nan() || a.target <= 0.0 {
        usage("--target must be positive");
    }
    a
}

impl Args {
    /// Production frame pixels over measured pixels.
    fn scale(&self) -> f64 {
        self.frame[0] as f64 * self.frame[1] as f64 / (self.res as f64 * self.res as f64)
    }
}

fn number<T: std::str::FromStr>(s: &str, flag: &str) -> T {
    // 1e6 is easier to type than 1000000.
    s.parse()
        .ok()
        .or_else(|| {
            s.parse::<f64>()
                .ok()
                .and_then(|f| format!("{f:.0}").parse().ok())
        })
        .unwrap_or_else(|| usage(&format!("{flag}: `{s}` is not a number")))
}

fn usage(why: &str) -> ! {
    if !why.is_empty() {
        eprintln!("set_size_curve: {why}");
    }
    eprintln!(
        "usage: set_size_curve [--quick] [--sizes T:L,...] [--target RELMSE] [--frame W,H] [--res N] [--face-res N] [--svg PATH] [--work DIR] [--power] [--from-csv FILE]..."
    );
    std::process::exit(2)
}

/// One line of the table.
struct Row {
    triangles: u64,
    lights: u64,
    mode: &'static str,
    full: Side,
    facade: Side,
    facade_bias_relmse: f64,
    facade_build_core_s: f64,
    facade_triangles: u64,
    reference_noise_relmse: f64,
}

/// One way of rendering the frame, measured.
#[derive(Clone, Copy)]
struct Side {
    /// Noise relMSE of one sample per pixel.
    noise_per_spp: f64,
    core_s_per_spp: f64,
    bvh_build_s: f64,
    memory_bytes: u64,
}

impl Side {
    /// Whole samples per pixel, at least one.
    fn spp_to(&self, target: f64, bias: f64) -> f64 {
        if target > bias {
            (self.noise_per_spp / (target - bias)).ceil().max(1.0)
        } else {
            f64::INFINITY
        }
    }

    /// A frame of `scale` times the measured pixels: its BVH build plus its samples.
    fn core_s_to(&self, target: f64, bias: f64, scale: f64) -> f64 {
        self.bvh_build_s + self.spp_to(target, bias) * self.core_s_per_spp * scale
    }
}

const FOREGROUND: &str = "  - { name: foreground, shape: sphere, subdivisions: 4, material: foreground, transform: { scale: 1, translate: [90, 1, 40] } }\n";

fn camera(res: u32) -> String {
    format!(
        "cameras:\n  shot: {{ position: [{}, 1.6, {}], look_at: [{}, {}, {}], fov: 24, resolution: [{res}, {res}], near: 0.01, far: 100000 }}\n",
        AT[0],
        AT[2] - 6.0,
        AT[0],
        AT[1],
        AT[2]
    )
}

/// The city's own scene with the foreground added and the shot's camera in place of its
/// own.
fn full_text(city_yaml: &str, res: u32, power: bool) -> String {
    let body = &city_yaml[..city_yaml.find("cameras:").expect("the city writes cameras")];
    let body = body
        .replacen(
            "materials:\n",
            "materials:\n  foreground: { diffuse: [0.8, 0.8, 0.8] }\n",
            1,
        )
        .replacen("objects:\n", &format!("objects:\n{FOREGROUND}"), 1);
    with_sampler(&(body + &camera(res)), power)
}

fn set_text(city_yaml: &str, power: bool) -> String {
    with_sampler(city_yaml, power)
}

fn facade_text(asset: &str, mode: &str, res: u32) -> String {
    format!(
        "materials:\n  foreground: {{ diffuse: [0.8, 0.8, 0.8] }}\nobjects:\n{FOREGROUND}facade: {{ asset: {asset}, mode: {mode} }}\n{}",
        camera(res)
    )
}

/// The city asks for the light tree; `--power` swaps it for power sampling.
fn with_sampler(yaml: &str, power: bool) -> String {
    assert!(
        yaml.contains("light_sampler: tree\n"),
        "the city asks for the tree"
    );
    if power {
        yaml.replace("light_sampler: tree\n", "light_sampler: power\n")
    } else {
        yaml.to_string()
    }
}

/// A render of `spp` split into two halves of independent seeds.
struct Halved {
    a: Image,
    b: Image,
    stats: [RenderStats; 2],
}

impl Halved {
    fn halves(&self) -> Halves<'_> {
        Halves {
            a: &self.a.rgba,
            b: &self.b.rgba,
        }
    }

    fn core_s_per_spp(&self) -> f64 {
        let spp: u32 = self.stats.iter().map(|s| s.spp.get()).sum();
        self.stats.iter().map(|s| s.cpu_seconds).sum::<f64>() / spp as f64
    }
}

fn render_once(p: &Prepared, spp: u32, seed: u64) -> (Image, RenderStats) {
    render::render(
        p,
        &RenderSettings {
            spp: Spp::new(spp).expect("spp > 0"),
            seed,
            max_depth: MaxDepth::Unbounded,
            ..Default::default()
        },
    )
    .expect("the shot's camera renders")
}

fn render_halves(p: &Prepared, spp: u32, seed: u64) -> Halved {
    let (a, sa) = render_once(p, spp / 2, seed);
    let (b, sb) = render_once(p, spp / 2, seed + 1);
    Halved {
        a,
        b,
        stats: [sa, sb],
    }
}

fn memory(s: &RenderStats) -> u64 {
    s.bvh_memory_bytes + s.texture_memory_bytes
}

fn load(text: &str, path: &Path) -> Scene {
    scene::load_str(text, path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Measures one city: the full set once, then the Facade in each mode.
fn measure(args: &Args, triangles: u64, emitters: u64) -> Vec<Row> {
    let t0 = Instant::now();
    let city = City::generate(CityParams {
        seed: 1,
        triangles,
        emitters,
    });
    let dir = args.work.join(format!("city-{triangles}-{emitters}"));
    city.write(&dir).expect("the work directory is writable");
    let city_yaml = std::fs::read_to_string(dir.join("scene.yaml")).expect("just written");
    let (made_triangles, made_emitters) = (city.triangles(), city.emitters);
    drop(city);
    eprintln!(
        "city {triangles}:{emitters}: {made_triangles} triangles, {made_emitters} emitters, written in {:.1} s",
        t0.elapsed().as_secs_f64()
    );

    // The Facade, from the set alone, captured where the foreground stands.
    let set = load(&set_text(&city_yaml, args.power), &dir.join("set.yaml"));
    let bake_settings = BakeSettings {
        facade: FacadeSettings {
            capture: CaptureSettings {
                at: DVec3::from_array(AT),
                resolution: args.face_res,
                tiles: 1,
                spp: Spp::new(CAPTURE_SPP).expect("> 0"),
                seed: 1,
                max_depth: MaxDepth::Unbounded,
            },
            mesh: MeshSettings {
                mode: MeshMode::Adaptive { tolerance: 0.01 },
                discontinuity: Discontinuity::Keep,
                sky_distance: None,
            },
        },
        threads: 0,
    };
    let baked = bake::bake(&set, &bake_settings, &dir.join("facade"), &|_, _, _| {})
        .expect("the city bakes");
    drop(set);
    eprintln!(
        "  Facade: {} triangles, {:.1} CPU s",
        baked.manifest.triangles, baked.cpu_seconds
    );

    // The full set.
    let full_scene = load(
        &full_text(&city_yaml, args.res, args.power),
        &dir.join("full.yaml"),
    );
    let full = Prepared::new(&full_scene, None).expect("the shot's camera");
    let reference = render_halves(&full, REFERENCE_SPP, 1000);
    let (denominator, _) = render_once(&full, REFERENCE_SPP / 2, 2000);
    let noisy = render_halves(&full, 2 * NOISE_SPP, 3000);
    let full_build = full.geometry.build_seconds;
    let full_light_bytes = full.lights.sampler_memory_bytes() as u64;
    drop(full);
    drop(full_scene);
    eprintln!(
        "  full set: {:.3} core s per spp, BVH {:.2} s",
        reference.core_s_per_spp(),
        full_build
    );

    // The foreground's pixels, the same in both modes.
    let mask = foreground_mask(args, &dir);
    let mut rows = Vec::new();
    for mode in ["lighting", "visible"] {
        let fs = load(
            &facade_text("facade", mode, args.res),
            &dir.join(format!("facade-{mode}.yaml")),
        );
        let p = Prepared::new(&fs, None).expect("the shot's camera");
        let converged = render_halves(&p, REFERENCE_SPP, 4000);
        let f_noisy = render_halves(&p, 2 * NOISE_SPP, 5000);
        let width = args.res;
        let bias = estimate::bias_blocks(
            converged.halves(),
            reference.halves(),
            &denominator.rgba,
            width,
            width,
            &mask,
        );
        let bias_hi = estimate::bootstrap_mean(&[bias], 7).map_or(f64::NAN, |e| e.ci95.hi.max(0.0));
        let side = |h: &Halved, build: f64, light_bytes: u64| Side {
            noise_per_spp: estimate::noise_relmse(h.halves(), reference.halves(), &mask)
                * (2 * NOISE_SPP) as f64,
            core_s_per_spp: h.core_s_per_spp(),
            bvh_build_s: build,
            memory_bytes: memory(&h.stats[0]) + light_bytes,
        };
        rows.push(Row {
            triangles: made_triangles,
            lights: made_emitters,
            mode,
            full: side(&noisy, full_build, full_light_bytes),
            facade: side(
                &f_noisy,
                p.geometry.build_seconds + p.facade.as_ref().map_or(0.0, |f| f.build_seconds),
                p.lights.sampler_memory_bytes() as u64,
            ),
            facade_bias_relmse: bias_hi,
            facade_build_core_s: baked.cpu_seconds,
            facade_triangles: baked.manifest.triangles as u64,
            reference_noise_relmse: estimate::noise_relmse(
                reference.halves(),
                reference.halves(),
                &mask,
            ),
        });
    }
    rows
}

/// The pixels the foreground covers fully: a lighting-mode render's alpha, where the
/// Facade is not visible.
fn foreground_mask(args: &Args, dir: &Path) -> Vec<bool> {
    let fs = load(
        &facade_text("facade", "lighting", args.res),
        &dir.join("facade-mask.yaml"),
    );
    let p = Prepared::new(&fs, None).expect("the shot's camera");
    let (img, _) = render_once(&p, 16, 1);
    img.rgba.iter().map(|p| p[3] == 1.0).collect()
}

fn csv_header() -> &'static str {
    "triangles,lights,mode,target_relmse,full_core_s_to_error,facade_core_s_to_error,speedup,full_memory_bytes,facade_memory_bytes,facade_build_core_s,full_bvh_build_s,facade_bvh_build_s,full_spp_to_error,facade_spp_to_error,full_noise_relmse_per_spp,facade_noise_relmse_per_spp,full_core_s_per_spp,facade_core_s_per_spp,facade_bias_relmse_hi,facade_triangles,reference_noise_relmse"
}

fn csv_row(r: &Row, args: &Args) -> String {
    let (target, scale) = (args.target, args.scale());
    let full = r.full.core_s_to(target, 0.0, scale);
    let fac = r.facade.core_s_to(target, r.facade_bias_relmse, scale);
    format!(
        "{},{},{},{target},{full:.4},{fac:.4},{:.2},{},{},{:.3},{:.3},{:.4},{:.1},{:.1},{:.4e},{:.4e},{:.4e},{:.4e},{:.3e},{},{:.2e}",
        r.triangles,
        r.lights,
        r.mode,
        full / fac,
        r.full.memory_bytes,
        r.facade.memory_bytes,
        r.facade_build_core_s,
        r.full.bvh_build_s,
        r.facade.bvh_build_s,
        r.full.spp_to(target, 0.0),
        r.facade.spp_to(target, r.facade_bias_relmse),
        r.full.noise_per_spp,
        r.facade.noise_per_spp,
        r.full.core_s_per_spp,
        r.facade.core_s_per_spp,
        r.facade_bias_relmse,
        r.facade_triangles,
        r.reference_noise_relmse,
    )
}

/// Cost to the target against triangles, log-log: the full set and the Facade, one line
/// per mode, over the rows whose lights grow with the set (`lights * 100 == triangles`)
/// and the light sweep at 1e6 triangles as separate marks.
fn svg(rows: &[Row], args: &Args) -> String {
    let (target, scale) = (args.target, args.scale());
    let (w, h, m) = (620.0, 360.0, 60.0);
    let pts: Vec<(f64, f64, &str, bool, bool)> = rows
        .iter()
        .flat_map(|r| {
            let diagonal = r.lights * 100 <= r.triangles * 2 && r.lights * 100 >= r.triangles / 2;
            [
                (r.full.core_s_to(target, 0.0, scale), true),
                (
                    r.facade.core_s_to(target, r.facade_bias_relmse, scale),
                    false,
                ),
            ]
            .into_iter()
            .filter(|(c, _)| c.is_finite() && *c > 0.0)
            .map(move |(c, full)| {
                (
                    (r.triangles as f64).log10(),
                    c.log10(),
                    r.mode,
                    full,
                    diagonal,
                )
            })
        })
        .collect();
    let (xlo, xhi) = (3.5, 7.5);
    let ylo = pts
        .iter()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min)
        .floor()
        - 0.2;
    let yhi = pts
        .iter()
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        + 0.2;
    let (ylo, yhi) = if ylo.is_finite() {
        (ylo, yhi)
    } else {
        (-2.0, 2.0)
    };
    let x = |v: f64| m + (v - xlo) / (xhi - xlo) * (w - 2.0 * m);
    let y = |v: f64| h - m - (v - ylo) / (yhi - ylo) * (h - 2.0 * m);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\">\n<rect x=\"{m}\" y=\"{m}\" width=\"{}\" height=\"{}\" fill=\"#fafafa\" stroke=\"#bbb\"/>\n",
        w - 2.0 * m,
        h - 2.0 * m
    );
    for d in 4..=7 {
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" font-size=\"11\" text-anchor=\"middle\">1e{d}</text>",
            x(d as f64),
            h - m + 16.0
        );
    }
    let mut d = ylo.ceil() as i32;
    while (d as f64) <= yhi {
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" font-size=\"11\" text-anchor=\"end\">1e{d}</text><line x1=\"{m}\" x2=\"{}\" y1=\"{}\" y2=\"{}\" stroke=\"#eee\"/>",
            m - 6.0,
            y(d as f64) + 4.0,
            w - m,
            y(d as f64),
            y(d as f64)
        );
        d += 1;
    }
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\" font-size=\"12\" text-anchor=\"middle\">set triangles (log)</text><text x=\"16\" y=\"{}\" font-size=\"12\" text-anchor=\"middle\" transform=\"rotate(-90 16 {})\">core s per {}x{} frame to relMSE {target} (log)</text>",
        w / 2.0,
        h - 14.0,
        h / 2.0,
        h / 2.0,
        args.frame[0],
        args.frame[1]
    );
    let series = [
        ("full set, lighting", true, "lighting", "#b00020"),
        ("Facade, lighting", false, "lighting", "#1b7f3b"),
        ("Facade, visible", false, "visible", "#1f5fbf"),
    ];
    for (k, (label, full, mode, colour)) in series.iter().enumerate() {
        let line: Vec<String> = pts
            .iter()
            .filter(|p| p.3 == *full && p.2 == *mode && p.4)
            .map(|p| format!("{:.1},{:.1}", x(p.0), y(p.1)))
            .collect();
        let _ = writeln!(
            s,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\"/>",
            line.join(" ")
        );
        for p in pts.iter().filter(|p| p.3 == *full && p.2 == *mode) {
            let _ = writeln!(
                s,
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{}\" fill=\"{}\" stroke=\"{colour}\"/>",
                x(p.0),
                y(p.1),
                if p.4 { 4 } else { 3 },
                if p.4 { colour } else { "white" }
            );
        }
        let _ = writeln!(
            s,
            "<rect x=\"{}\" y=\"{}\" width=\"12\" height=\"4\" fill=\"{colour}\"/><text x=\"{}\" y=\"{}\" font-size=\"11\">{label}</text>",
            m + 10.0,
            m + 12.0 + 16.0 * k as f64,
            m + 28.0,
            m + 17.0 + 16.0 * k as f64
        );
    }
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\" font-size=\"10\" fill=\"#555\">filled: lights = triangles / 100; open: 1e6 triangles, 1e2..1e5 lights</text>",
        m + 10.0,
        m + 12.0 + 16.0 * 3.0 + 4.0
    );
    s + "</svg>\n"
}

/// Rows of an earlier run's CSV: the measured columns, not the costs derived from them.
fn rows_from_csv(path: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| usage(&format!("{}: {e}", path.display())));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    lines
        .enumerate()
        .map(|(k, line)| {
            let cells: Vec<&str> = line.split(',').collect();
            let get = |name: &str| -> &str {
                header
                    .iter()
                    .position(|h| *h == name)
                    .and_then(|i| cells.get(i).copied())
                    .unwrap_or_else(|| {
                        usage(&format!("{}:{}: no column {name}", path.display(), k + 2))
                    })
            };
            let f = |name: &str| -> f64 { number(get(name), name) };
            let side = |who: &str| Side {
                noise_per_spp: f(&format!("{who}_noise_relmse_per_spp")),
                core_s_per_spp: f(&format!("{who}_core_s_per_spp")),
                bvh_build_s: f(&format!("{who}_bvh_build_s")),
                memory_bytes: f(&format!("{who}_memory_bytes")) as u64,
            };
            Row {
                triangles: f("triangles") as u64,
                lights: f("lights") as u64,
                mode: match get("mode") {
                    "lighting" => "lighting",
                    "visible" => "visible",
                    other => usage(&format!("{}:{}: mode {other}", path.display(), k + 2)),
                },
                full: side("full"),
                facade: side("facade"),
                facade_bias_relmse: f("facade_bias_relmse_hi"),
                facade_build_core_s: f("facade_build_core_s"),
                facade_triangles: f("facade_triangles") as u64,
                reference_noise_relmse: f("reference_noise_relmse"),
            }
        })
        .collect()
}

fn main() {
    let args = parse_args();
    let start = Instant::now();
    println!("{}", csv_header());
    let mut rows = Vec::new();
    if !args.from_csv.is_empty() {
        for path in &args.from_csv {
            for r in rows_from_csv(path) {
                println!("{}", csv_row(&r, &args));
                rows.push(r);
            }
        }
    }
    let sizes = if args.from_csv.is_empty() {
        &args.sizes[..]
    } else {
        &[]
    };
    if !sizes.is_empty() {
        std::fs::create_dir_all(&args.work).expect("the work directory");
    }
    for &(t, l) in sizes {
        for r in measure(&args, t, l) {
            println!("{}", csv_row(&r, &args));
            rows.push(r);
        }
        // The city's files are large at the top end and not needed again.
        let _ = std::fs::remove_dir_all(args.work.join(format!("city-{t}-{l}")));
    }
    if let Some(parent) = args.svg.parent() {
        let _ = std::fs::create_dir_all(parent);
    }
    std::fs::write(&args.svg, svg(&rows, &args)).expect("the plot is writable");
    eprintln!(
        "done in {:.0} s; plot: {}",
        start.elapsed().as_secs_f64(),
        args.svg.display()
    );
}
