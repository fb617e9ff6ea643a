//! The built-in shapes, as indexed triangle meshes in object space, wound counter-clockwise
//! when seen from their front (outer) side.

use glam::DVec3;

#[derive(Debug)]
pub(crate) struct TriMesh {
    pub positions: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
}

/// The square [-1,1]^2 at z = 0 with normal +Z (Mitsuba's `rectangle`).
pub(crate) fn rectangle() -> TriMesh {
    TriMesh {
        positions: vec![
            DVec3::new(-1.0, -1.0, 0.0),
            DVec3::new(1.0, -1.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(-1.0, 1.0, 0.0),
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    }
}

/// The cube [-1,1]^3 with outward normals (Mitsuba's `cube`): 24 vertices, 12 triangles.
pub(crate) fn cube() -> TriMesh {
    let mut positions = Vec::with_capacity(24);
    let mut triangles = Vec::with_capacity(12);
    // Each face: its normal axis and sign, and two in-plane axes (u, v) with u x v = normal.
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut n = DVec3::ZERO;
            n[axis] = sign;
            let mut u = DVec3::ZERO;
            u[(axis + 1) % 3] = 1.0;
            let v = n.cross(u);
            let base = positions.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                positions.push(n + u * a + v * b);
            }
            triangles.push([base, base + 1, base + 2]);
            triangles.push([base, base + 2, base + 3]);
        }
    }
    TriMesh {
        positions,
        triangles,
    }
}

/// The unit sphere as an icosahedron subdivided `level` times (20 * 4^level triangles),
/// every vertex on the sphere, normals outwards.
pub(crate) fn sphere(level: u32) -> TriMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<DVec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut midpoint = std::collections::HashMap::<(u32, u32), u32>::new();
        let mut mid = |a: u32, b: u32, positions: &mut Vec<DVec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *midpoint.entry(key).or_insert_with(|| {
                positions.push(((positions[a as usize] + positions[b as usize]) * 0.5).normalize());
                positions.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(triangles.len() * 4);
        for [a, b, c] in triangles {
            let ab = mid(a, b, &mut positions);
            let bc = mid(b, c, &mut positions);
            let ca = mid(c, a, &mut positions);
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = next;
    }
    TriMesh {
        positions,
        triangles,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn face_normal(m: &TriMesh, t: [u32; 3]) -> DVec3 {
        let [a, b, c] = t.map(|i| m.positions[i as usize]);
        (b - a).cross(c - a)
    }

    #[test]
    fn closed_shapes_wind_outwards() {
        for m in [cube(), sphere(0), sphere(3)] {
            for &t in &m.triangles {
                let centroid = t.iter().map(|&i| m.positions[i as usize]).sum::<DVec3>() / 3.0;
                assert!(face_normal(&m, t).dot(centroid) > 0.0);
            }
        }
    }

    #[test]
    fn rectangle_faces_plus_z_and_sphere_counts_match() {
        let r = rectangle();
        for &t in &r.triangles {
            assert!(face_normal(&r, t).normalize().abs_diff_eq(DVec3::Z, 1e-12));
        }
        assert_eq!(sphere(4).triangles.len(), 20 * 256);
        assert!(
            sphere(4)
                .positions
                .iter()
                .all(|p| (p.length() - 1.0).abs() < 1e-12)
        );
    }
}
