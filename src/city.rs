//! A procedural city (issue 14): a deterministic, seeded set whose size is set by two
//! knobs, triangles (1e4 to 1e7) and emitters (1e2 to 1e5), for measuring how the full
//! set's cost and the Facade's grow with the set. Blocks of buildings whose walls are
//! gridded into floors and bays, a window in each bay (dark glass, or lit: an emitter),
//! street lights along every street (a pole and an emissive lamp), trees (an icosphere
//! crown on a trunk), a ground plane and a night sky.
//!
//! It writes a scene file and its OBJ meshes ([`City::write`]), so the set is an
//! ordinary input: `facade render`, a sequence's `set:`, and Mitsuba (which reads the same
//! OBJ files) all take it.

use std::fmt::Write as _;
use std::io::{self, Write as _};
use std::path::Path;

/// What to build.
#[derive(Debug, Clone, Copy)]
pub struct CityParams {
    pub seed: u64,
    /// Triangles wanted (the city is as many blocks as come closest).
    pub triangles: u64,
    /// Emitters wanted: street lamps first, then lit windows (at most one per window).
    pub emitters: u64,
}

/// A group of triangles sharing a material or an emission.
#[derive(Debug, Default, Clone)]
pub struct Group {
    pub name: &'static str,
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

impl Group {
    fn new(name: &'static str) -> Group {
        Group {
            name,
            ..Group::default()
        }
    }

    /// A quad a, b, c, d (counter-clockwise seen from its front).
    fn quad(&mut self, a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) {
        let i = self.positions.len() as u32;
        self.positions.extend([a, b, c, d]);
        self.triangles
            .extend([[i, i + 1, i + 2], [i, i + 2, i + 3]]);
    }

    /// An axis-aligned box from `lo` to `hi`, faces outwards, without its bottom.
    fn open_box(&mut self, lo: [f64; 3], hi: [f64; 3]) {
        let [x0, y0, z0] = lo;
        let [x1, y1, z1] = hi;
        self.quad([x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]);
        self.quad([x1, y0, z0], [x0, y0, z0], [x0, y1, z0], [x1, y1, z0]);
        self.quad([x1, y0, z1], [x1, y0, z0], [x1, y1, z0], [x1, y1, z1]);
        self.quad([x0, y0, z0], [x0, y0, z1], [x0, y1, z1], [x0, y1, z0]);
        self.quad([x0, y1, z1], [x1, y1, z1], [x1, y1, z0], [x0, y1, z0]);
    }

    /// An icosphere of `level` subdivisions (20 * 4^level triangles), the scene's own.
    fn sphere(&mut self, centre: [f64; 3], radius: f64, level: u32) {
        let unit = crate::scene::primitives::sphere(level);
        let base = self.positions.len() as u32;
        self.positions.extend(unit.positions.iter().map(|p| {
            [
                centre[0] + radius * p.x,
                centre[1] + radius * p.y,
                centre[2] + radius * p.z,
            ]
        }));
        self.triangles
            .extend(unit.triangles.iter().map(|t| t.map(|i| i + base)));
    }
}

/// The generated city: its groups, in the order of [`GROUPS`].
#[derive(Debug, Clone)]
pub struct City {
    pub params: CityParams,
    pub blocks: u32,
    pub groups: Vec<Group>,
    /// Emitting objects: lamps and lit windows.
    pub emitters: u64,
}

/// A group's name, material (linear albedo) and emission.
pub type GroupLook = (&'static str, [f32; 3], Option<[f32; 3]>);

/// Each group's material and emission; emissive groups reflect nothing.
pub const GROUPS: [GroupLook; 9] = [
    ("walls", [0.55, 0.5, 0.45], None),
    ("roofs", [0.3, 0.3, 0.32], None),
    ("glass", [0.04, 0.05, 0.06], None),
    ("poles", [0.2, 0.2, 0.22], None),
    ("trunks", [0.25, 0.17, 0.1], None),
    ("crowns", [0.12, 0.3, 0.1], None),
    ("warm_windows", [0.0; 3], Some([6.0, 4.2, 2.4])),
    ("cool_windows", [0.0; 3], Some([3.0, 3.6, 4.5])),
    ("lamps", [0.0; 3], Some([40.0, 30.0, 16.0])),
];

/// The seeded stream (splitmix64), with a range draw.
use crate::estimate::SplitMix as Rng;

impl Rng {
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// Block pitch (a block and its street), metres.
const PITCH: f64 = 100.0;
const STREET: f64 = 20.0;
/// Buildings per block side.
const PER_SIDE: usize = 3;
/// Street lamps per block (along two of its sides: each street is shared).
const LAMPS_PER_BLOCK: usize = 8;
const TREES_PER_BLOCK: usize = 6;
/// Storey height and bay width, metres.
const STOREY: f64 = 3.5;
const BAY: f64 = 4.0;

/// One building: where it stands and how it is divided.
struct Building {
    lo: [f64; 2],
    hi: [f64; 2],
    storeys: u32,
}

/// Triangles of one building: per wall bay a wall quad and a window quad, and a roof.
fn building_triangles(b: &Building) -> u64 {
    let bays = |w: f64| ((w / BAY).floor() as u64).max(1);
    let around = 2 * (bays(b.hi[0] - b.lo[0]) + bays(b.hi[1] - b.lo[1]));
    around * b.storeys as u64 * 4 + 2
}

fn block_buildings(rng: &mut Rng, origin: [f64; 2]) -> Vec<Building> {
    let lot = (PITCH - STREET) / PER_SIDE as f64;
    let mut out = Vec::new();
    for i in 0..PER_SIDE {
        for j in 0..PER_SIDE {
            let (x, z) = (origin[0] + i as f64 * lot, origin[1] + j as f64 * lot);
            let (w, d) = (rng.range(0.6, 0.9) * lot, rng.range(0.6, 0.9) * lot);
            let (ox, oz) = (rng.range(0.0, lot - w), rng.range(0.0, lot - d));
            // Mostly low, a few towers.
            let storeys = if rng.unit() < 0.15 {
                rng.range(12.0, 30.0)
            } else {
                rng.range(2.0, 8.0)
            } as u32;
            out.push(Building {
                lo: [x + ox, z + oz],
                hi: [x + ox + w, z + oz + d],
                storeys,
            });
        }
    }
    out
}

impl City {
    /// Generates the city for `params`: as many blocks (a square-ish grid) as bring the
    /// triangle count closest to `params.triangles`.
    pub fn generate(params: CityParams) -> City {
        // Triangles per block, measured on the seeded layout of a few blocks.
        let mut probe = Rng(params.seed);
        let per_block: f64 = (0..8)
            .map(|k| {
                let b = block_buildings(&mut probe, [k as f64 * PITCH, 0.0]);
                b.iter().map(building_triangles).sum::<u64>() as f64
                    + (LAMPS_PER_BLOCK * 12) as f64
                    + (TREES_PER_BLOCK * (10 + 80)) as f64
            })
            .sum::<f64>()
            / 8.0;
        let blocks = ((params.triangles as f64 / per_block).round() as u32).max(1);
        let side = (blocks as f64).sqrt().ceil() as u32;
        let mut rng = Rng(params.seed);
        let mut g: Vec<Group> = GROUPS.iter().map(|(n, _, _)| Group::new(n)).collect();
        let (walls, roofs, glass, poles, trunks, crowns) = (0, 1, 2, 3, 4, 5);
        let (warm, cool, lamps) = (6, 7, 8);
        let lamp_count = (blocks as u64 * LAMPS_PER_BLOCK as u64).min(params.emitters);
        let mut windows: Vec<[[f64; 3]; 4]> = Vec::new();
        let mut lamp_spots = Vec::new();
        for k in 0..blocks {
            let origin = [(k % side) as f64 * PITCH, (k / side) as f64 * PITCH];
            for b in block_buildings(&mut rng, origin) {
                let h = b.storeys as f64 * STOREY;
                let (x0, z0, x1, z1) = (b.lo[0], b.lo[1], b.hi[0], b.hi[1]);
                g[roofs].quad([x0, h, z1], [x1, h, z1], [x1, h, z0], [x0, h, z0]);
                // Walls counter-clockwise seen from outside: (start, end) along the ground.
                for (s, e) in [
                    ([x0, z1], [x1, z1]),
                    ([x1, z1], [x1, z0]),
                    ([x1, z0], [x0, z0]),
                    ([x0, z0], [x0, z1]),
                ] {
                    let len = ((e[0] - s[0]).powi(2) + (e[1] - s[1]).powi(2)).sqrt();
                    let bays = ((len / BAY).floor() as u32).max(1);
                    let (dx, dz) = ((e[0] - s[0]) / bays as f64, (e[1] - s[1]) / bays as f64);
                    // Outward normal (the wall runs counter-clockwise seen from above).
                    let (nx, nz) = (-dz / dx.hypot(dz), dx / dx.hypot(dz));
                    for f in 0..b.storeys {
                        let (y0, y1) = (f as f64 * STOREY, (f + 1) as f64 * STOREY);
                        for i in 0..bays {
                            let (ax, az) = (s[0] + dx * i as f64, s[1] + dz * i as f64);
                            let (bx, bz) = (ax + dx, az + dz);
                            g[walls].quad([ax, y0, az], [bx, y0, bz], [bx, y1, bz], [ax, y1, az]);
                            // The window: the bay's middle, 5 cm proud of the wall.
                            let lerp = |t: f64| {
                                (
                                    ax + (bx - ax) * t + nx * 0.05,
                                    az + (bz - az) * t + nz * 0.05,
                                )
                            };
                            let ((wx0, wz0), (wx1, wz1)) = (lerp(0.25), lerp(0.75));
                            let (wy0, wy1) = (y0 + 0.9, y1 - 0.6);
                            windows.push([
                                [wx0, wy0, wz0],
                                [wx1, wy0, wz1],
                                [wx1, wy1, wz1],
                                [wx0, wy1, wz0],
                            ]);
                        }
                    }
                }
            }
            // Lamps along the block's south and west streets, trees on its pavements.
            for l in 0..LAMPS_PER_BLOCK {
                let t = (l / 2) as f64 / (LAMPS_PER_BLOCK / 2) as f64 * (PITCH - STREET) + 5.0;
                let at = if l % 2 == 0 {
                    [origin[0] + t, origin[1] - 2.0]
                } else {
                    [origin[0] - 2.0, origin[1] + t]
                };
                lamp_spots.push(at);
            }
            for _ in 0..TREES_PER_BLOCK {
                let (x, z) = (
                    origin[0] + rng.range(0.0, PITCH - STREET),
                    origin[1] - rng.range(4.0, 8.0),
                );
                let r = rng.range(1.5, 3.0);
                g[trunks].open_box([x - 0.15, 0.0, z - 0.15], [x + 0.15, 2.5, z + 0.15]);
                g[crowns].sphere([x, 2.5 + r, z], r, 1);
            }
        }
        // Emitters: the first lamps in street order, then windows lit at random.
        for (n, at) in lamp_spots.iter().enumerate() {
            let [x, z] = *at;
            g[poles].open_box([x - 0.08, 0.0, z - 0.08], [x + 0.08, 6.0, z + 0.08]);
            if (n as u64) < lamp_count {
                // Facing down, just under the pole's top.
                g[lamps].quad(
                    [x - 0.3, 5.9, z - 0.3],
                    [x + 0.3, 5.9, z - 0.3],
                    [x + 0.3, 5.9, z + 0.3],
                    [x - 0.3, 5.9, z + 0.3],
                );
            }
        }
        let lit_wanted = params
            .emitters
            .saturating_sub(lamp_count)
            .min(windows.len() as u64);
        // Lit windows: the `lit_wanted` whose own seeded draw is lowest. A window's draw
        // depends only on the seed and its index (windows are numbered block by block, so
        // the first blocks' windows have the same numbers in every city), so cities lit in
        // the same proportion light the same windows near the origin: the cost curve
        // (examples/set_size_curve.rs) compares sets that differ in size, not in which
        // window happens to shine beside its foreground.
        let draw =
            |i: usize| Rng(params.seed ^ (i as u64).wrapping_mul(0x2545_f491_4f6c_dd1d)).next();
        let mut order: Vec<(u64, u32)> = (0..windows.len()).map(|i| (draw(i), i as u32)).collect();
        let mut lit = vec![false; windows.len()];
        if lit_wanted > 0 {
            order.select_nth_unstable(lit_wanted as usize - 1);
            for &(_, i) in &order[..lit_wanted as usize] {
                lit[i as usize] = true;
            }
        }
        for (i, [a, b, c, d]) in windows.into_iter().enumerate() {
            let group = if !lit[i] {
                glass
            } else if i % 3 == 0 {
                cool
            } else {
                warm
            };
            g[group].quad(a, b, c, d);
        }
        City {
            params,
            blocks,
            groups: g,
            emitters: lamp_count + lit_wanted,
        }
    }

    pub fn triangles(&self) -> u64 {
        self.groups
            .iter()
            .map(|g| g.triangles.len() as u64)
            .sum::<u64>()
            + 2
    }

    /// The city's extent on the ground, metres: (x, z) from 0.
    pub fn extent(&self) -> [f64; 2] {
        let side = (self.blocks as f64).sqrt().ceil();
        [side * PITCH, (self.blocks as f64 / side).ceil() * PITCH]
    }

    /// Writes `dir/scene.yaml` and one OBJ per non-empty group (`dir/<group>.obj`), with
    /// a camera at street level looking down the first avenue.
    pub fn write(&self, dir: &Path) -> io::Result<()> {
        std::fs::create_dir_all(dir)?;
        let mut yaml = format!(
            "# facade city: seed {}, {} blocks, {} triangles, {} emitters (examples/city.rs)\nmaterials:\n",
            self.params.seed,
            self.blocks,
            self.triangles(),
            self.emitters
        );
        for (name, albedo, emission) in GROUPS {
            if emission.is_none() {
                let _ = writeln!(
                    yaml,
                    "  {name}: {{ diffuse: [{}, {}, {}] }}",
                    albedo[0], albedo[1], albedo[2]
                );
            }
        }
        yaml +=
            "  ground: { diffuse: [0.18, 0.18, 0.2] }\n  black: { diffuse: [0, 0, 0] }\nobjects:\n";
        let [ex, ez] = self.extent();
        let _ = writeln!(
            yaml,
            "  - name: ground\n    shape: rectangle\n    material: ground\n    transform: {{ scale: [{}, {}, 1], rotate: {{ axis: [1, 0, 0], degrees: -90 }}, translate: [{}, 0, {}] }}",
            ex / 2.0 + 50.0,
            ez / 2.0 + 50.0,
            ex / 2.0 - 10.0,
            ez / 2.0 - 10.0
        );
        for (group, (name, _, emission)) in self.groups.iter().zip(GROUPS) {
            if group.triangles.is_empty() {
                continue;
            }
            write_obj(&dir.join(format!("{name}.obj")), group)?;
            let _ = write!(
                yaml,
                "  - name: {name}\n    shape: obj\n    file: {name}.obj\n"
            );
            match emission {
                None => {
                    let _ = writeln!(yaml, "    material: {name}");
                }
                Some(e) => {
                    let _ = writeln!(
                        yaml,
                        "    material: black\n    emission: [{}, {}, {}]",
                        e[0], e[1], e[2]
                    );
                }
            }
        }
        let _ = writeln!(
            yaml,
            "environment: {{ constant: [0.01, 0.012, 0.03] }}\nlight_sampler: tree\ncameras:\n  street: {{ position: [-10, 1.7, -6], look_at: [{}, 8, {}], fov: 60, resolution: [640, 360] }}\n  above: {{ position: [{}, {}, {}], look_at: [{}, 0, {}], fov: 50, resolution: [640, 360] }}",
            ex * 0.5,
            ez * 0.3,
            -ex * 0.2,
            ex.max(ez) * 0.6,
            -ez * 0.2,
            ex * 0.5,
            ez * 0.5
        );
        crate::atomic::write_bytes_atomically(&dir.join("scene.yaml"), yaml.as_bytes())
    }
}

/// One group as OBJ text, written then renamed.
fn write_obj(path: &Path, g: &Group) -> io::Result<()> {
    crate::atomic::write_atomically(path, |f| {
        let mut w = io::BufWriter::with_capacity(1 << 20, f);
        writeln!(w, "# {}: {} triangles", g.name, g.triangles.len())?;
        for p in &g.positions {
            // Millimetres are plenty, and keep the files small.
            writeln!(w, "v {:.3} {:.3} {:.3}", p[0], p[1], p[2])?;
        }
        for t in &g.triangles {
            writeln!(w, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
        }
        w.flush()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_knobs_set_the_size_and_a_seed_makes_the_same_city() {
        for (triangles, emitters) in [(10_000u64, 100u64), (100_000, 1_000), (1_000_000, 100_000)] {
            let c = City::generate(CityParams {
                seed: 7,
                triangles,
                emitters,
            });
            let got = c.triangles() as f64;
            assert!(
                (got / triangles as f64 - 1.0).abs() < 0.35,
                "asked {triangles} triangles, got {got}"
            );
            let most = c.groups[8].triangles.len() as u64 / 2
                + (c.groups[6].triangles.len() + c.groups[7].triangles.len()) as u64 / 2;
            assert_eq!(c.emitters, most, "emitters counted as made");
            assert!(c.emitters <= emitters);
            if triangles >= 100_000 {
                assert_eq!(c.emitters, emitters, "enough windows to light");
            }
        }
        let a = City::generate(CityParams {
            seed: 3,
            triangles: 50_000,
            emitters: 500,
        });
        let b = City::generate(CityParams {
            seed: 3,
            triangles: 50_000,
            emitters: 500,
        });
        let c = City::generate(CityParams {
            seed: 4,
            triangles: 50_000,
            emitters: 500,
        });
        assert_eq!(a.groups[0].positions, b.groups[0].positions);
        assert_ne!(a.groups[0].positions, c.groups[0].positions);
    }

    #[test]
    fn a_written_city_loads_as_a_scene_with_its_triangles_and_lights() {
        let dir = std::env::temp_dir().join(format!("facade-city-{}", std::process::id()));
        let city = City::generate(CityParams {
            seed: 1,
            triangles: 10_000,
            emitters: 200,
        });
        city.write(&dir).unwrap();
        let scene = crate::scene::load_file(&dir.join("scene.yaml")).unwrap();
        assert_eq!(scene.triangle_count() as u64, city.triangles());
        let emitting: usize = scene
            .meshes
            .iter()
            .filter(|m| m.emission.is_some())
            .map(|m| m.triangles.len())
            .sum();
        assert_eq!(
            emitting as u64,
            2 * city.emitters,
            "two triangles per emitter"
        );
        assert_eq!(scene.cameras.len(), 2);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
