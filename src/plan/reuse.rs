//! Which shots share which Facade.
//!
//! A shot with `facade: auto` reuses an automatic Facade when its whole camera path stays
//! within the parallax radius of that Facade's capture point:
//!
//! ```text
//! r = p * d * (fov / w)
//! ```
//!
//! where d is the distance from the capture point to the nearest surface of the set (the
//! nearest captured depth), fov the shot's field of view in radians (the smallest over its
//! path), w its image width in pixels and p the budget in pixels (`run.parallax_pixels`).
//! Moving the eye by r shifts a surface at distance d by at most r / d radians, which is
//! p pixels of that shot. Otherwise a new Facade is planned at the centre (mean position)
//! of the shot's camera path. Named Facades serve the shots that name them; Facades no
//! shot uses are not planned.

use super::FacadeUse;
use crate::sequence::{FacadeChoice, FacadeDef, Sequence, Shot};
use glam::DVec3;

/// Nearest distance from `p` to the set's triangles (infinite for an empty set).
pub(crate) fn nearest_surface(seq: &Sequence, p: DVec3) -> f64 {
    let mut best = f64::INFINITY;
    for m in &seq.set.meshes {
        for t in &m.triangles {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            best = best.min(point_triangle_distance(p, a, b, c));
        }
    }
    best
}

/// Ericson, Real-Time Collision Detection 5.1.5 (closest point on a triangle).
fn point_triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return ap.length();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return bp.length();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (p - (a + ab * v)).length();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return cp.length();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (p - (a + ac * w)).length();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * w)).length();
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (p - (a + ab * v + ac * w)).length()
}

/// Camera positions of a shot: every frame, or 257 evenly spaced ones for long shots.
fn path(shot: &Shot) -> Vec<DVec3> {
    let n = shot.frame_count();
    let samples = n.min(257);
    (0..samples)
        .map(|k| {
            let frame = if samples == 1 {
                shot.first
            } else {
                shot.first + ((n - 1) * k / (samples - 1)) as i64
            };
            shot.camera.at(frame).position
        })
        .collect()
}

fn radius(seq: &Sequence, shot: &Shot, d: f64) -> f64 {
    let fov = shot
        .camera
        .keys
        .iter()
        .map(|k| k.fov)
        .fold(f64::INFINITY, f64::min)
        .to_radians();
    seq.run.parallax_pixels * d * fov / shot.validate.width.max(1) as f64
}

pub(crate) fn assign(seq: &Sequence) -> Vec<(FacadeDef, FacadeUse)> {
    let mut out: Vec<(FacadeDef, FacadeUse)> = Vec::new();
    for f in &seq.facades {
        let shots: Vec<String> = seq
            .shots
            .iter()
            .filter(|s| s.facade == FacadeChoice::Named(f.name.clone()))
            .map(|s| s.name.clone())
            .collect();
        if !shots.is_empty() {
            let reasons = shots
                .iter()
                .map(|s| format!("{s}: names `{}`", f.name))
                .collect();
            out.push((
                f.clone(),
                FacadeUse {
                    facade: f.name.clone(),
                    at: f.settings.capture.at.to_array(),
                    auto: false,
                    shots,
                    reasons,
                },
            ));
        }
    }
    let mut auto: Vec<(FacadeDef, FacadeUse, f64)> = Vec::new();
    for shot in seq.shots.iter().filter(|s| s.facade == FacadeChoice::Auto) {
        let positions = path(shot);
        let joined = auto.iter_mut().find_map(|(def, u, d)| {
            let r = radius(seq, shot, *d);
            let at = def.settings.capture.at;
            let far = positions.iter().map(|p| p.distance(at)).fold(0.0, f64::max);
            (far <= r).then(|| {
                u.shots.push(shot.name.clone());
                u.reasons.push(format!("{}: camera path stays within {far:.3} of the capture point, inside the parallax radius {r:.3} (nearest surface {d:.3}, {} px)", shot.name, seq.run.parallax_pixels));
            })
        });
        if joined.is_none() {
            let centre = positions.iter().sum::<DVec3>() / positions.len() as f64;
            let d = nearest_surface(seq, centre);
            let r = radius(seq, shot, d);
            let far = positions
                .iter()
                .map(|p| p.distance(centre))
                .fold(0.0, f64::max);
            let name = format!("auto-{}", auto.len() + 1);
            let note = if far <= r {
                String::new()
            } else {
                format!(
                    "; the path itself spans {far:.3}, beyond the radius {r:.3}: expect parallax error"
                )
            };
            let mut settings = seq.auto_facade.settings;
            settings.capture.at = centre;
            let def = FacadeDef {
                name: name.clone(),
                settings,
            };
            let reason = format!(
                "{}: new Facade at the centre of its camera path (nearest surface {d:.3}){note}",
                shot.name
            );
            auto.push((
                def,
                FacadeUse {
                    facade: name,
                    at: centre.to_array(),
                    auto: true,
                    shots: vec![shot.name.clone()],
                    reasons: vec![reason],
                },
                d,
            ));
        }
    }
    out.extend(auto.into_iter().map(|(d, u, _)| (d, u)));
    out
}

/// Whether `p` is enclosed by the set: most of 14 rays from it (the axes and the cube
/// diagonals) first meet the back side of a surface. (Most, not all: sets overlap, like
/// a box sunk a centimetre into the floor.) A Facade captured there would see mostly
/// the inside of that object.
pub(crate) fn inside_closed_object(seq: &Sequence, p: DVec3) -> bool {
    let mut dirs = vec![
        DVec3::X,
        DVec3::NEG_X,
        DVec3::Y,
        DVec3::NEG_Y,
        DVec3::Z,
        DVec3::NEG_Z,
    ];
    for x in [-1.0, 1.0] {
        for y in [-1.0, 1.0] {
            for z in [-1.0, 1.0] {
                dirs.push(DVec3::new(x, y, z).normalize());
            }
        }
    }
    let backs = dirs.iter().filter(|d| {
        let mut best = (f64::INFINITY, false);
        for m in &seq.set.meshes {
            for t in &m.triangles {
                let [a, b, c] = t.map(|i| m.positions[i as usize]);
                let (e1, e2) = (b - a, c - a);
                let h = d.cross(e2);
                let det = e1.dot(h);
                if det.abs() < 1e-300 {
                    continue;
                }
                let s = p - a;
                let u = s.dot(h) / det;
                let q = s.cross(e1);
                let v = d.dot(q) / det;
                let tt = e2.dot(q) / det;
                if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && tt > 0.0 && tt < best.0 {
                    best = (tt, e1.cross(e2).dot(**d) > 0.0);
                }
            }
        }
        best.0.is_finite() && best.1
    });
    backs.count() > dirs.len() / 2
}

/// Warnings about the planned Facades (capture points inside closed objects).
pub(crate) fn warnings(seq: &Sequence, uses: &[FacadeUse]) -> Vec<String> {
    uses.iter()
        .filter(|u| inside_closed_object(seq, DVec3::from_array(u.at)))
        .map(|u| format!("the capture point of Facade `{}` ({:.3}, {:.3}, {:.3}) is inside a closed object of the set: the Facade would see only that object's inside", u.facade, u.at[0], u.at[1], u.at[2]))
        .collect()
}
