//! Object transforms: `scale`, then `rotate`, then `translate`, or one explicit matrix.

use super::yaml::{MatrixSpec, TransformSpec};
use glam::{DMat3, DMat4, DVec3, DVec4};

/// Why a transform can't be built: a message, and the place of the value at fault where
/// it has one (else the caller points at the `transform:` key).
#[derive(Debug)]
pub(crate) struct TransformError {
    pub message: String,
    pub at: Option<serde_saphyr::Location>,
}

impl From<String> for TransformError {
    fn from(message: String) -> Self {
        TransformError { message, at: None }
    }
}

impl From<&str> for TransformError {
    fn from(message: &str) -> Self {
        message.to_string().into()
    }
}

/// Builds the matrix of a transform spec.
pub(crate) fn to_matrix(spec: &TransformSpec) -> Result<DMat4, TransformError> {
    if let Some(m) = &spec.matrix {
        if spec.scale.is_some() || spec.rotate.is_some() || spec.translate.is_some() {
            return Err("`matrix` cannot be combined with `scale`, `rotate` or `translate`".into());
        }
        return affine_matrix(&m.value).map_err(|message| TransformError {
            message,
            at: Some(m.referenced),
        });
    }
    let scale = spec
        .scale
        .as_ref()
        .map(|s| DVec3::from_array(s.value.0))
        .unwrap_or(DVec3::ONE);
    if scale.cmpeq(DVec3::ZERO).any() {
        return Err(TransformError {
            message: format!("`scale` must not be zero on any axis, found {scale}"),
            at: spec.scale.as_ref().map(|s| s.referenced),
        });
    }
    let mut rotation = DMat3::IDENTITY;
    for r in spec.rotate.iter().flat_map(|r| r.0.iter()) {
        let a = &r.axis.value;
        let axis = DVec3::new(a[0].0, a[1].0, a[2].0);
        if axis.length_squared() == 0.0 {
            return Err(TransformError {
                message: "a rotation `axis` must not be the zero vector".into(),
                at: Some(r.axis.referenced),
            });
        }
        // Later rotations apply after earlier ones.
        rotation = DMat3::from_axis_angle(axis.normalize(), r.degrees.0.to_radians()) * rotation;
    }
    let translate = spec
        .translate
        .map(|t| DVec3::new(t[0].0, t[1].0, t[2].0))
        .unwrap_or(DVec3::ZERO);
    Ok(DMat4::from_translation(translate) * DMat4::from_mat3(rotation) * DMat4::from_scale(scale))
}

/// A row-major 4x4 (or 3x4) affine matrix, translation in the last column.
pub(crate) fn affine_matrix(spec: &MatrixSpec) -> Result<DMat4, String> {
    let rows = &spec.0;
    if !(rows.len() == 3 || rows.len() == 4) || rows.iter().any(|r| r.len() != 4) {
        let shape: Vec<usize> = rows.iter().map(|r| r.len()).collect();
        return Err(format!(
            "expected a matrix of 4 rows of 4 numbers (or 3 rows, the last row being 0 0 0 1), found rows of lengths {shape:?}"
        ));
    }
    if rows.len() == 4 {
        let last: Vec<f64> = rows[3].iter().map(|n| n.0).collect();
        if last != [0.0, 0.0, 0.0, 1.0] {
            return Err(format!(
                "the last matrix row must be [0, 0, 0, 1] (affine), found {last:?}"
            ));
        }
    }
    let r = |i: usize| DVec4::new(rows[i][0].0, rows[i][1].0, rows[i][2].0, rows[i][3].0);
    let m = DMat4::from_cols(r(0), r(1), r(2), DVec4::new(0.0, 0.0, 0.0, 1.0)).transpose();
    if m.determinant() == 0.0 {
        return Err("the matrix is singular (it flattens space)".into());
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::yaml::{Num, RotateSpec, RotationSpec, ScaleSpec};
    use serde_saphyr::{Location, Spanned};

    fn spanned<T>(v: T) -> Spanned<T> {
        Spanned::new(v, Location::UNKNOWN, Location::UNKNOWN)
    }

    #[test]
    fn scale_rotate_translate_matches_mitsuba_large_box() {
        // The Cornell box's large box: its matrix is written out in the reference README.
        let spec = TransformSpec {
            scale: Some(spanned(ScaleSpec([0.3, 0.61, 0.3]))),
            rotate: Some(RotateSpec(vec![RotationSpec {
                axis: spanned([Num(0.0), Num(1.0), Num(0.0)]),
                degrees: Num(18.25),
            }])),
            translate: Some([Num(-0.33), Num(-0.4), Num(-0.28)]),
            matrix: None,
        };
        let m = to_matrix(&spec).unwrap();
        let expected = [
            [0.28491, 0.0, 0.0939491, -0.33],
            [0.0, 0.61, 0.0, -0.4],
            [-0.0939491, 0.0, 0.28491, -0.28],
        ];
        for (i, row) in expected.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert!(
                    (m.row(i)[j] - v).abs() < 1e-6,
                    "m[{i}][{j}] = {} != {v}",
                    m.row(i)[j]
                );
            }
        }
    }

    #[test]
    fn matrix_rows_are_row_major_and_bad_shapes_are_refused() {
        let rows = |v: &[&[f64]]| {
            MatrixSpec(
                v.iter()
                    .map(|r| r.iter().map(|x| Num(*x)).collect())
                    .collect(),
            )
        };
        let m = affine_matrix(&rows(&[
            &[1., 0., 0., 5.],
            &[0., 1., 0., 6.],
            &[0., 0., 1., 7.],
        ]))
        .unwrap();
        assert_eq!(m.transform_point3(DVec3::ZERO), DVec3::new(5.0, 6.0, 7.0));
        assert!(affine_matrix(&rows(&[&[1., 0., 0.], &[0., 1., 0.], &[0., 0., 1.]])).is_err());
        assert!(
            affine_matrix(&rows(&[
                &[0., 0., 0., 0.],
                &[0., 1., 0., 0.],
                &[0., 0., 1., 0.]
            ]))
            .is_err()
        );
    }
}
