//! Which of a NIfTI header's two transforms places the volume: the sform
//! (`srow_*`, any affine) or the qform (quaternion, `qoffset`, `pixdim`).
//!
//! Files written by registration tools often carry both, and they can
//! disagree. Two rules are in use, and a user must be able to pick the one
//! their other tools follow ([`NiftiTransform`]):
//!
//! * **ITK** (`itkNiftiImageIO.cxx`, `SetImageIOOrientationFromNIfTI`, ITK ≥
//!   5.3; SimpleITK, 3D Slicer, ANTs): the sform when it and the qform are the
//!   same matrix to 1e-5; otherwise the sform only if it decomposes into a
//!   rotation and scales (normalised columns orthonormal to 1e-4) and either
//!   there is no qform or `sform_code` is 1 (scanner anatomical) — or both
//!   codes are set and `S·Qᵀ` is the identity to 1e-4 (which the code writes
//!   as its test for "very similar"; it overrides the first test). Else the
//!   qform, and with no qform an error ("ITK only supports orthonormal
//!   direction cosines"). Spacing is `pixdim`, direction the chosen matrix's
//!   normalised columns, origin its translation. ITK's `IsAffine` also
//!   checks the 4×4's condition number; a header's bottom row is always
//!   (0, 0, 0, 1), so that test only fails for a singular 3×3 (caught by the
//!   orthonormality test) or a translation ~10¹⁶ times the voxel size
//!   (refused by `Geometry::validate` anyway).
//! * **nibabel** (`get_best_affine`): the sform when `sform_code > 0`, else
//!   the qform when `qform_code > 0`; the affine is kept as it is (spacing =
//!   column lengths).
//!
//! With both codes 0 both rules fall back to `diag(pixdim)` at the origin.
//! Matrices are in the header's RAS; the caller converts to LPS.

use std::str::FromStr;

use super::v1::Header;

/// The rule choosing between sform and qform.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NiftiTransform {
    /// ITK's (SimpleITK, 3D Slicer): the default, so brickcast places a
    /// file where those tools do.
    #[default]
    Itk,
    /// nibabel's: the sform whenever `sform_code > 0`.
    Nibabel,
}

impl FromStr for NiftiTransform {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "itk" => Ok(NiftiTransform::Itk),
            "nibabel" => Ok(NiftiTransform::Nibabel),
            _ => Err(format!("unknown NIfTI transform rule '{s}' (itk, nibabel)")),
        }
    }
}

impl NiftiTransform {
    pub fn name(self) -> &'static str {
        match self {
            NiftiTransform::Itk => "itk",
            NiftiTransform::Nibabel => "nibabel",
        }
    }
}

/// Which transform a rule picked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Method {
    Sform,
    Qform,
    /// Neither code set: `diag(pixdim)` at the origin.
    Pixdim,
}

impl Method {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Method::Sform => "sform",
            Method::Qform => "qform",
            Method::Pixdim => "pixdim",
        }
    }
}

/// A 4×4 voxel → RAS matrix, row-major.
pub(crate) type Mat4 = [[f64; 4]; 4];

/// The sform as nifti1_io holds it (`sto_xyz`): zero when `sform_code <= 0`.
pub(crate) fn sform(h: &Header) -> Mat4 {
    if h.sform_code <= 0 {
        return [[0.0; 4]; 4];
    }
    let r = h.srow;
    [r[0], r[1], r[2], [0.0, 0.0, 0.0, 1.0]]
}

/// The qform (`qto_xyz`): the quaternion, `|pixdim|` and qfac when
/// `qform_code > 0`, else `diag(pixdim)` (NIfTI method 1).
pub(crate) fn qform(h: &Header) -> Mat4 {
    let p = [h.pixdim[1], h.pixdim[2], h.pixdim[3]];
    if h.qform_code <= 0 {
        return [
            [p[0], 0.0, 0.0, 0.0],
            [0.0, p[1], 0.0, 0.0],
            [0.0, 0.0, p[2], 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
    }
    let [b, c, d] = h.quatern;
    // a is implied by unit length; rounding can push b²+c²+d² a hair past 1.
    let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
    let rot = [
        [a * a + b * b - c * c - d * d, 2.0 * (b * c - a * d), 2.0 * (b * d + a * c)],
        [2.0 * (b * c + a * d), a * a + c * c - b * b - d * d, 2.0 * (c * d - a * b)],
        [2.0 * (b * d - a * c), 2.0 * (c * d + a * b), a * a + d * d - c * c - b * b],
    ];
    let qfac = if h.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
    let s = [p[0].abs(), p[1].abs(), p[2].abs() * qfac];
    let o = h.qoffset;
    let row = |r: usize| [rot[r][0] * s[0], rot[r][1] * s[1], rot[r][2] * s[2], o[r]];
    [row(0), row(1), row(2), [0.0, 0.0, 0.0, 1.0]]
}

/// The transform `rule` picks for this header, and why (for `info`), or
/// ITK's refusal.
pub(crate) fn choose(h: &Header, rule: NiftiTransform) -> Result<(Method, String), String> {
    let (s_code, q_code) = (h.sform_code.max(0), h.qform_code.max(0));
    if s_code == 0 && q_code == 0 {
        return Ok((Method::Pixdim, "no sform or qform: sform_code and qform_code are 0".into()));
    }
    if rule == NiftiTransform::Nibabel {
        let m = if s_code > 0 { Method::Sform } else { Method::Qform };
        return Ok((m, format!("nibabel's rule: sform_code {s_code}, qform_code {q_code}")));
    }
    let (s, q) = (sform(h), qform(h));
    let mut use_sform = same_matrix(&s, &q);
    let mut why = if use_sform {
        "the sform and qform are the same matrix".to_string()
    } else {
        format!("sform_code {s_code}, qform_code {q_code}: the qform")
    };
    if s_code != 0 {
        if !rotation_and_scales(&s) {
            if !use_sform {
                why = "the sform is sheared or singular: the qform".into();
            }
        } else if q_code == 0 {
            use_sform = true;
            why = "no qform; the sform is a rotation and scales".into();
        } else if s_code == 1 {
            use_sform = true;
            why = "sform_code 1 (scanner) and the sform is a rotation and scales".into();
        } else {
            use_sform = s_times_q_transposed_is_identity(&s, &q);
            why = if use_sform {
                format!("sform_code {s_code} and S·Qᵀ = I")
            } else {
                format!("sform_code {s_code} is not 1 (scanner) and the qform differs: the qform")
            };
        }
    }
    if use_sform {
        Ok((Method::Sform, format!("ITK's rule: {why}")))
    } else if q_code != 0 {
        Ok((Method::Qform, format!("ITK's rule: {why}")))
    } else {
        Err(
            "the sform is sheared or singular and there is no qform: ITK reads no orientation from it \
             (--nifti-transform nibabel uses the sform as it is)"
                .into(),
        )
    }
}

/// ITK's first test: the 3×3 parts equal to 1e-5 element by element, the
/// translation columns and bottom rows to 1e-7 in the 1-norm.
fn same_matrix(s: &Mat4, q: &Mat4) -> bool {
    let linear = (0..3).all(|i| (0..3).all(|j| (s[i][j] - q[i][j]).abs() <= 1e-5));
    let column: f64 = (0..4).map(|i| (s[i][3] - q[i][3]).abs()).sum();
    let bottom: f64 = (0..4).map(|j| (s[3][j] - q[3][j]).abs()).sum();
    linear && column <= 1e-7 && bottom <= 1e-7
}

/// ITK's "decomposable without skew": an affine bottom row, and the 3×3's
/// normalised columns `R` with `R·Rᵀ` the identity to 1e-4.
fn rotation_and_scales(s: &Mat4) -> bool {
    let bottom = (s[3][3] - 1.0).abs() + s[3][..3].iter().map(|v| v.abs()).sum::<f64>();
    if s.iter().flatten().any(|v| !v.is_finite()) || bottom > f32::EPSILON as f64 {
        return false;
    }
    let cols = [0, 1, 2].map(|j| {
        let c = [s[0][j], s[1][j], s[2][j]];
        let n = c.iter().map(|v| v * v).sum::<f64>().sqrt();
        // A zero column stays zero (vnl's normalize), and fails below.
        if n > 0.0 {
            c.map(|v| v / n)
        } else {
            c
        }
    });
    // (R·Rᵀ)[i][k] = Σⱼ R[i][j]·R[k][j], with R[i][j] = cols[j][i].
    (0..3).all(|i| {
        (0..3).all(|k| {
            let v: f64 = (0..3).map(|j| cols[j][i] * cols[j][k]).sum();
            (v - if i == k { 1.0 } else { 0.0 }).abs() <= 1e-4
        })
    })
}

/// ITK's "very similar" test as written: `S·Qᵀ` (4×4) is the identity to 1e-4.
fn s_times_q_transposed_is_identity(s: &Mat4, q: &Mat4) -> bool {
    (0..4).all(|i| {
        (0..4).all(|k| {
            let v: f64 = (0..4).map(|j| s[i][j] * q[k][j]).sum();
            (v - if i == k { 1.0 } else { 0.0 }).abs() <= 1e-4
        })
    })
}

#[cfg(test)]
mod tests {
    use nifti::NiftiHeader;

    use super::*;

    /// A header with a qform of quaternion (0, 0, d) and an sform of rows `srow`.
    fn header(qform_code: i16, sform_code: i16, d: f32, srow: [[f32; 4]; 3]) -> Header {
        Header::from_nifti1(&NiftiHeader {
            qform_code,
            sform_code,
            pixdim: [1.0, 0.5, 0.5, 2.0, 1.0, 1.0, 1.0, 1.0],
            quatern_d: d,
            quatern_x: 1.0,
            quatern_y: 2.0,
            quatern_z: 3.0,
            srow_x: srow[0],
            srow_y: srow[1],
            srow_z: srow[2],
            ..Default::default()
        })
    }

    /// The qform of `header(.., d = 0, ..)` as sform rows: the "same" matrix.
    const SAME: [[f32; 4]; 3] = [[0.5, 0.0, 0.0, 1.0], [0.0, 0.5, 0.0, 2.0], [0.0, 0.0, 2.0, 3.0]];
    /// A rotation (90° about z) and scales that differ from the qform.
    const ROTATED: [[f32; 4]; 3] = [[0.0, -0.5, 0.0, 10.0], [0.5, 0.0, 0.0, 20.0], [0.0, 0.0, 2.0, 30.0]];
    /// A shear.
    const SHEARED: [[f32; 4]; 3] = [[0.5, 0.3, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0], [0.0, 0.0, 2.0, 0.0]];

    fn itk(h: &Header) -> Result<Method, String> {
        choose(h, NiftiTransform::Itk).map(|(m, _)| m)
    }

    #[test]
    fn itk_rule_takes_each_branch() {
        // Neither code: pixdim.
        assert_eq!(itk(&header(0, 0, 0.0, ROTATED)), Ok(Method::Pixdim));
        // Same matrix: sform, whatever the codes (here 3, Talairach; S·Qᵀ ≠ I
        // would say qform, but equal matrices with sform_code 3 still reach
        // the S·Qᵀ test, which overrides: ITK's code as written).
        assert_eq!(itk(&header(1, 1, 0.0, SAME)), Ok(Method::Sform));
        assert_eq!(itk(&header(1, 3, 0.0, SAME)), Ok(Method::Qform));
        // No qform, sform a rotation: sform.
        assert_eq!(itk(&header(0, 2, 0.0, ROTATED)), Ok(Method::Sform));
        // sform_code 1 (scanner), rotation, disagreeing qform: sform.
        assert_eq!(itk(&header(1, 1, 0.0, ROTATED)), Ok(Method::Sform));
        // sform_code 2 (aligned), disagreeing qform: qform (nibabel: sform).
        let aligned = header(1, 2, 0.0, ROTATED);
        assert_eq!(itk(&aligned), Ok(Method::Qform));
        assert_eq!(choose(&aligned, NiftiTransform::Nibabel).unwrap().0, Method::Sform);
        // Sheared sform with a qform: qform; without one: ITK's refusal.
        assert_eq!(itk(&header(1, 1, 0.0, SHEARED)), Ok(Method::Qform));
        let e = itk(&header(0, 1, 0.0, SHEARED)).unwrap_err();
        assert!(e.contains("sheared") && e.contains("nibabel"), "{e}");
        assert_eq!(
            choose(&header(0, 1, 0.0, SHEARED), NiftiTransform::Nibabel).unwrap().0,
            Method::Sform
        );
        // qform only.
        assert_eq!(itk(&header(1, 0, 1.0, ROTATED)), Ok(Method::Qform));
        // A negative code counts as unknown, as in nifti1_io.
        assert_eq!(itk(&header(-1, 2, 0.0, ROTATED)), Ok(Method::Sform));
    }

    #[test]
    fn itk_s_times_q_transposed_test_accepts_unit_rigid_forms() {
        // Unit spacing, no translation, the same rotation: S·Qᵀ = I, so an
        // aligned (code 2) sform that matches the qform is used.
        let mut h = header(1, 2, 0.0, [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]);
        h.pixdim = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        h.qoffset = [0.0; 3];
        assert_eq!(itk(&h), Ok(Method::Sform));
        assert_eq!("itk".parse(), Ok(NiftiTransform::Itk));
        assert!("fsl".parse::<NiftiTransform>().unwrap_err().contains("itk, nibabel"));
    }
}
