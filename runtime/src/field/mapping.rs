//! Field mappings: where a field's voxels sit in the world, following
//! Field3D's `NullFieldMapping`, `MatrixFieldMapping` and
//! `FrustumFieldMapping`.
//!
//! # Spaces
//!
//! * **Voxel space**: continuous voxel coordinates; voxel `i`'s centre is at
//!   `i + 0.5`.
//! * **Local space**: `[0, 1]^3` over the field's *extents* (not the data
//!   window): `voxel = local * res + extents.min`, `res = extents.max -
//!   extents.min + 1` per axis.
//! * **World space**: given by the mapping.
//!
//! # Mappings
//!
//! * **Null**: world space *is* voxel space (Field3D's null mapping).
//! * **Matrix**: a local-to-world 4x4 matrix per time sample. Matrices are
//!   held here in glam's column-vector convention (`world = M * local`);
//!   files store Imath's row-vector matrices (`world = local * M`, translation
//!   in the last row), which are the same 16 numbers read in column-major
//!   order: [`from_imath`] / [`to_imath`] convert.
//! * **Frustum**: per time sample, a screen-to-world and a camera-to-world
//!   matrix. Screen space is `[-1, 1]^2` in x and y, the camera looks down
//!   -Z. Local x, y are `(screen + 1) / 2`. Local z depends on the z
//!   distribution: *perspective* uses screen-space z directly (voxels
//!   thinner near the camera); *uniform* is linear in camera depth between
//!   the near and far planes, `z = (-camera.z - near) / (far - near)`. Near
//!   and far are the camera depths of the screen-space points (0, 0, 0) and
//!   (0, 0, 1) of each time sample.
//!
//! # Time
//!
//! Time samples are sorted by time. At time `t` the mapping uses the
//! element-wise linear interpolation of the matrices of the two samples
//! around `t` (and of near / far), clamped to the first / last sample, as
//! Field3D's `Curve` does. [`Mapping::at`] resolves a mapping at one time
//! into a [`MappingAt`] holding both directions, so a ray resolves its
//! mapping once and then converts points both ways without inverting
//! matrices per point.

use glam::{DMat4, DVec3, DVec4};
use serde::Serialize;

use super::{Box3i, FieldError};

/// Converts 16 numbers in Imath order (row-vector, row-major) into a glam
/// column-vector matrix.
pub fn from_imath(m: &[f64; 16]) -> DMat4 {
    DMat4::from_cols_array(m)
}

/// Converts a glam column-vector matrix into Imath's 16 numbers.
pub fn to_imath(m: &DMat4) -> [f64; 16] {
    m.to_cols_array()
}

/// How a frustum mapping spaces its z slices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ZDistribution {
    Perspective,
    Uniform,
}

impl ZDistribution {
    /// Field3D's name.
    pub fn name(self) -> &'static str {
        match self {
            ZDistribution::Perspective => "perspective",
            ZDistribution::Uniform => "uniform",
        }
    }
}

/// Local-to-world matrices over time.
#[derive(Debug, Clone, PartialEq)]
pub struct MatrixMapping {
    samples: Vec<(f64, DMat4)>,
}

/// Frustum matrices over time.
#[derive(Debug, Clone, PartialEq)]
pub struct FrustumMapping {
    /// (time, screen-to-world, camera-to-world).
    samples: Vec<(f64, DMat4, DMat4)>,
    /// (near, far) per sample.
    planes: Vec<(f64, f64)>,
    z: ZDistribution,
}

/// A field's placement in the world.
#[derive(Debug, Clone, PartialEq)]
pub enum Mapping {
    Null,
    Matrix(MatrixMapping),
    Frustum(FrustumMapping),
}

/// Rejects non-finite and (numerically) singular matrices and returns the
/// inverse.
///
/// Singularity is judged scale-free with Hadamard's inequality:
/// `|det| <= prod_i |row_i|` (and likewise for columns), with equality for
/// orthogonal rows. The ratio is near 0 only for a nearly dependent set;
/// taking the better of the row and column ratios keeps it independent of
/// where the translation sits (row- or column-vector convention), so a grid
/// of tiny voxels far from the origin is accepted.
pub(crate) fn check_matrix(m: &DMat4, what: &str) -> Result<DMat4, FieldError> {
    if !m.to_cols_array().iter().all(|v| v.is_finite()) {
        return Err(FieldError(format!("{what} has a NaN or infinite entry")));
    }
    let det = m.determinant();
    let cols = [m.x_axis, m.y_axis, m.z_axis, m.w_axis];
    let rows = [m.row(0), m.row(1), m.row(2), m.row(3)];
    let hadamard = |v: &[glam::DVec4; 4]| v.iter().map(|x| x.length()).product::<f64>();
    let ratio = |h: f64| if h > 0.0 { det.abs() / h } else { 0.0 };
    let conditioning = ratio(hadamard(&cols)).max(ratio(hadamard(&rows)));
    // `conditioning` is NaN-free here (finite det, non-negative norms).
    if !det.is_finite() || conditioning <= 1e-12 {
        return Err(FieldError(format!("{what} is singular (determinant {det})")));
    }
    let inv = m.inverse();
    if !inv.to_cols_array().iter().all(|v| v.is_finite()) {
        return Err(FieldError(format!("{what} cannot be inverted")));
    }
    Ok(inv)
}

fn check_times<T>(samples: &mut [(f64, T)]) -> Result<(), FieldError> {
    if samples.is_empty() {
        return Err(FieldError("a mapping needs at least one time sample".into()));
    }
    if samples.iter().any(|s| !s.0.is_finite()) {
        return Err(FieldError("a mapping time sample is NaN or infinite".into()));
    }
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    if samples.windows(2).any(|w| w[0].0 == w[1].0) {
        return Err(FieldError("two mapping time samples share one time".into()));
    }
    Ok(())
}

/// The bracketing samples and weight of `t` among sorted `times`.
/// Shared with the frustum kd-tree so its planes interpolate exactly as
/// point lookups do.
pub(crate) fn bracket(times: impl Fn(usize) -> f64, n: usize, t: f64) -> (usize, usize, f64) {
    if n == 1 || t.is_nan() || t <= times(0) {
        return (0, 0, 0.0);
    }
    if t >= times(n - 1) {
        return (n - 1, n - 1, 0.0);
    }
    // Few samples in practice: a linear scan is fastest.
    let mut i = 0;
    while i + 1 < n && times(i + 1) <= t {
        i += 1;
    }
    let (t0, t1) = (times(i), times(i + 1));
    (i, i + 1, (t - t0) / (t1 - t0))
}

pub(crate) fn lerp_mat(a: &DMat4, b: &DMat4, w: f64) -> DMat4 {
    if w == 0.0 {
        return *a;
    }
    *a * (1.0 - w) + *b * w
}

impl MatrixMapping {
    /// A mapping from (time, local-to-world) samples (column-vector
    /// convention). Rejects NaN, singular matrices and duplicate times.
    pub fn new(mut samples: Vec<(f64, DMat4)>) -> Result<MatrixMapping, FieldError> {
        check_times(&mut samples)?;
        for (t, m) in &samples {
            check_matrix(m, &format!("local-to-world matrix at time {t}"))?;
        }
        Ok(MatrixMapping { samples })
    }

    /// A static mapping from a voxel-to-world matrix (voxel space as in this
    /// module: voxel `i`'s centre at `i + 0.5`) for a field with `extents`:
    /// `local_to_world = voxel_to_world * translate(extents.min) *
    /// scale(res)`.
    ///
    /// For OpenVDB grids, whose index space puts voxel `i`'s centre at the
    /// integer `i`, pass `index_to_world * translate(-0.5)`.
    pub fn from_voxel_to_world(voxel_to_world: DMat4, extents: Box3i) -> Result<MatrixMapping, FieldError> {
        let size = extents.size()?;
        let origin =
            DVec3::new(f64::from(extents.min[0]), f64::from(extents.min[1]), f64::from(extents.min[2]));
        let res = DVec3::new(size[0] as f64, size[1] as f64, size[2] as f64);
        Self::fixed(voxel_to_world * DMat4::from_translation(origin) * DMat4::from_scale(res))
    }

    /// A single, static local-to-world matrix.
    pub fn fixed(local_to_world: DMat4) -> Result<MatrixMapping, FieldError> {
        Self::new(vec![(0.0, local_to_world)])
    }

    pub fn samples(&self) -> &[(f64, DMat4)] {
        &self.samples
    }

    /// Local-to-world at time `t`.
    pub fn local_to_world(&self, t: f64) -> DMat4 {
        let (a, b, w) = bracket(|i| self.samples[i].0, self.samples.len(), t);
        lerp_mat(&self.samples[a].1, &self.samples[b].1, w)
    }
}

impl FrustumMapping {
    /// A mapping from (time, screen-to-world, camera-to-world) samples.
    pub fn new(
        mut samples: Vec<(f64, DMat4, DMat4)>,
        z: ZDistribution,
    ) -> Result<FrustumMapping, FieldError> {
        let mut keyed: Vec<(f64, (DMat4, DMat4))> = samples.drain(..).map(|(t, a, b)| (t, (a, b))).collect();
        check_times(&mut keyed)?;
        let mut planes = Vec::with_capacity(keyed.len());
        for (t, (ss, cs)) in &keyed {
            check_matrix(ss, &format!("screen-to-world matrix at time {t}"))?;
            let ws_to_cs = check_matrix(cs, &format!("camera-to-world matrix at time {t}"))?;
            let near = -ws_to_cs.project_point3(ss.project_point3(DVec3::ZERO)).z;
            let far = -ws_to_cs.project_point3(ss.project_point3(DVec3::Z)).z;
            if !(near.is_finite() && far.is_finite() && far != near) {
                return Err(FieldError(format!(
                    "frustum at time {t} has degenerate near/far planes ({near}, {far})"
                )));
            }
            planes.push((near, far));
        }
        Ok(FrustumMapping { samples: keyed.into_iter().map(|(t, (a, b))| (t, a, b)).collect(), planes, z })
    }

    /// (time, screen-to-world, camera-to-world) samples.
    pub fn samples(&self) -> &[(f64, DMat4, DMat4)] {
        &self.samples
    }

    pub fn z_distribution(&self) -> ZDistribution {
        self.z
    }

    /// (near, far) of each time sample.
    pub fn planes(&self) -> &[(f64, f64)] {
        &self.planes
    }
}

impl Mapping {
    /// A static matrix mapping placing the extents' local cube at
    /// `[min, max]` in the world.
    pub fn world_box(min: DVec3, max: DVec3) -> Result<Mapping, FieldError> {
        let m = DMat4::from_translation(min) * DMat4::from_scale(max - min);
        Ok(Mapping::Matrix(MatrixMapping::fixed(m)?))
    }

    /// Field3D's class name.
    pub fn class_name(&self) -> &'static str {
        match self {
            Mapping::Null => "NullFieldMapping",
            Mapping::Matrix(_) => "MatrixFieldMapping",
            Mapping::Frustum(_) => "FrustumFieldMapping",
        }
    }

    /// Number of time samples (1 for the null mapping).
    pub fn time_samples(&self) -> usize {
        match self {
            Mapping::Null => 1,
            Mapping::Matrix(m) => m.samples.len(),
            Mapping::Frustum(f) => f.samples.len(),
        }
    }

    /// This mapping placed by the object-to-world transform `t` (a
    /// volume's `transform`): at every time, `world = T(time) * old
    /// world`. The result is sampled at the union of both sets of sample
    /// times, each sample `T(u) * M(u)` with both curves interpolated (and
    /// clamped) as [`Mapping::at`] does; between the union's times it is
    /// interpolated element-wise again, as every mapping is. A null
    /// mapping becomes a matrix mapping (its voxel space placed by `t`);
    /// a frustum's screen-to-world and camera-to-world are both composed
    /// (the camera depths, and so a uniform z distribution, are unchanged).
    /// When every composed sample is the same matrix, one sample (at the
    /// first time) is kept: a constant curve is a static mapping.
    pub fn transformed(&self, t: &MatrixMapping, extents: Box3i) -> Result<Mapping, FieldError> {
        let mut times: Vec<f64> = t.samples.iter().map(|s| s.0).collect();
        let own: Vec<f64> = match self {
            Mapping::Null => Vec::new(),
            Mapping::Matrix(m) => m.samples.iter().map(|s| s.0).collect(),
            Mapping::Frustum(f) => f.samples.iter().map(|s| s.0).collect(),
        };
        times.extend(own);
        times.sort_by(f64::total_cmp);
        times.dedup();
        let collapse = |mut v: Vec<(f64, DMat4)>| {
            if v.iter().all(|s| s.1 == v[0].1) {
                v.truncate(1);
            }
            v
        };
        Ok(match self {
            Mapping::Null => {
                let l2w = MatrixMapping::from_voxel_to_world(DMat4::IDENTITY, extents)?.samples[0].1;
                let samples = t.samples.iter().map(|(u, m)| (*u, *m * l2w)).collect();
                Mapping::Matrix(MatrixMapping::new(collapse(samples))?)
            }
            Mapping::Matrix(m) => {
                let samples = times.iter().map(|&u| (u, t.local_to_world(u) * m.local_to_world(u))).collect();
                Mapping::Matrix(MatrixMapping::new(collapse(samples))?)
            }
            Mapping::Frustum(f) => {
                let mut samples: Vec<(f64, DMat4, DMat4)> = Vec::with_capacity(times.len());
                for &u in &times {
                    let (a, b, w) = bracket(|i| f.samples[i].0, f.samples.len(), u);
                    let tu = t.local_to_world(u);
                    let ss = lerp_mat(&f.samples[a].1, &f.samples[b].1, w);
                    let cs = lerp_mat(&f.samples[a].2, &f.samples[b].2, w);
                    samples.push((u, tu * ss, tu * cs));
                }
                if samples.iter().all(|s| s.1 == samples[0].1 && s.2 == samples[0].2) {
                    samples.truncate(1);
                }
                Mapping::Frustum(FrustumMapping::new(samples, f.z)?)
            }
        })
    }

    /// Resolves the mapping at `time` for a field with `extents`.
    pub fn at(&self, time: f64, extents: Box3i) -> MappingAt {
        let size = extents.size().unwrap_or([1, 1, 1]);
        let origin =
            DVec3::new(f64::from(extents.min[0]), f64::from(extents.min[1]), f64::from(extents.min[2]));
        let res = DVec3::new(size[0] as f64, size[1] as f64, size[2] as f64);
        let kind = match self {
            Mapping::Null => Resolved::Null,
            Mapping::Matrix(m) => {
                let l2w = m.local_to_world(time);
                // Interpolated matrices of valid samples can still be
                // singular (e.g. a flip over time); fall back to the nearest
                // sample's inverse rather than produce NaN.
                let w2l = check_matrix(&l2w, "").unwrap_or_else(|_| {
                    let (a, _, _) = bracket(|i| m.samples[i].0, m.samples.len(), time);
                    m.samples[a].1.inverse()
                });
                Resolved::Matrix { l2w, w2l }
            }
            Mapping::Frustum(f) => {
                let (a, b, w) = bracket(|i| f.samples[i].0, f.samples.len(), time);
                let ss2ws = lerp_mat(&f.samples[a].1, &f.samples[b].1, w);
                let cs2ws = lerp_mat(&f.samples[a].2, &f.samples[b].2, w);
                let near = f.planes[a].0 * (1.0 - w) + f.planes[b].0 * w;
                let far = f.planes[a].1 * (1.0 - w) + f.planes[b].1 * w;
                Resolved::Frustum {
                    ws2ss: ss2ws.inverse(),
                    ws2cs: cs2ws.inverse(),
                    ss2ws,
                    cs2ws,
                    near,
                    far,
                    z: f.z,
                }
            }
        };
        MappingAt { kind, origin, res }
    }
}

// Resolved mappings live on the stack once per ray; boxing the frustum
// variant would add an allocation per ray.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
enum Resolved {
    Null,
    Matrix { l2w: DMat4, w2l: DMat4 },
    Frustum { ss2ws: DMat4, ws2ss: DMat4, cs2ws: DMat4, ws2cs: DMat4, near: f64, far: f64, z: ZDistribution },
}

/// A mapping resolved at one time, with both directions ready.
#[derive(Debug, Clone, Copy)]
pub struct MappingAt {
    kind: Resolved,
    origin: DVec3,
    res: DVec3,
}

impl MappingAt {
    pub fn local_to_voxel(&self, p: DVec3) -> DVec3 {
        p * self.res + self.origin
    }

    pub fn voxel_to_local(&self, p: DVec3) -> DVec3 {
        (p - self.origin) / self.res
    }

    pub fn world_to_local(&self, p: DVec3) -> DVec3 {
        match self.kind {
            Resolved::Null => self.voxel_to_local(p),
            Resolved::Matrix { w2l, .. } => w2l.transform_point3(p),
            Resolved::Frustum { ws2ss, ws2cs, near, far, z, .. } => {
                let ss = project(&ws2ss, p);
                let lz = match z {
                    ZDistribution::Perspective => ss.z,
                    ZDistribution::Uniform => {
                        let cs = project(&ws2cs, p);
                        (-cs.z - near) / (far - near)
                    }
                };
                DVec3::new((ss.x + 1.0) * 0.5, (ss.y + 1.0) * 0.5, lz)
            }
        }
    }

    pub fn local_to_world(&self, p: DVec3) -> DVec3 {
        match self.kind {
            Resolved::Null => self.local_to_voxel(p),
            Resolved::Matrix { l2w, .. } => l2w.transform_point3(p),
            Resolved::Frustum { ss2ws, ws2cs, cs2ws, near, far, z, .. } => {
                let (sx, sy) = (p.x * 2.0 - 1.0, p.y * 2.0 - 1.0);
                match z {
                    ZDistribution::Perspective => project(&ss2ws, DVec3::new(sx, sy, p.z)),
                    ZDistribution::Uniform => {
                        // Walk the screen point's ray in camera space (a
                        // straight line) to the wanted depth.
                        let cn = project(&ws2cs, project(&ss2ws, DVec3::new(sx, sy, 0.0)));
                        let cf = project(&ws2cs, project(&ss2ws, DVec3::new(sx, sy, 1.0)));
                        let depth = near + p.z * (far - near);
                        let (dn, df) = (-cn.z, -cf.z);
                        let t = if df != dn { (depth - dn) / (df - dn) } else { 0.0 };
                        project(&cs2ws, cn + (cf - cn) * t)
                    }
                }
            }
        }
    }

    pub fn world_to_voxel(&self, p: DVec3) -> DVec3 {
        match self.kind {
            Resolved::Null => p,
            _ => self.local_to_voxel(self.world_to_local(p)),
        }
    }

    pub fn voxel_to_world(&self, p: DVec3) -> DVec3 {
        match self.kind {
            Resolved::Null => p,
            _ => self.local_to_world(self.voxel_to_local(p)),
        }
    }

    /// The world-to-voxel map as one (projective) matrix, when it is one:
    /// null, matrix and perspective frustum mappings. `None` for uniform
    /// frustums, whose z is not projective.
    pub fn world_to_voxel_matrix(&self) -> Option<DMat4> {
        let l2v = DMat4::from_translation(self.origin) * DMat4::from_scale(self.res);
        match self.kind {
            Resolved::Null => Some(DMat4::IDENTITY),
            Resolved::Matrix { w2l, .. } => Some(l2v * w2l),
            Resolved::Frustum { ws2ss, z, .. } => match z {
                ZDistribution::Perspective => {
                    // local = (ss.xy + 1) / 2, ss.z.
                    let s2l = DMat4::from_cols(
                        DVec4::new(0.5, 0.0, 0.0, 0.0),
                        DVec4::new(0.0, 0.5, 0.0, 0.0),
                        DVec4::new(0.0, 0.0, 1.0, 0.0),
                        DVec4::new(0.5, 0.5, 0.0, 1.0),
                    );
                    Some(l2v * s2l * ws2ss)
                }
                ZDistribution::Uniform => None,
            },
        }
    }

    /// World AABB of the voxel box (inclusive voxel indices, so the box
    /// spans `[min, max + 1]` in voxel space).
    pub fn voxel_box_world_bounds(&self, b: Box3i) -> ([f64; 3], [f64; 3]) {
        let lo = DVec3::new(f64::from(b.min[0]), f64::from(b.min[1]), f64::from(b.min[2]));
        let hi = DVec3::new(f64::from(b.max[0]) + 1.0, f64::from(b.max[1]) + 1.0, f64::from(b.max[2]) + 1.0);
        let mut mn = DVec3::splat(f64::INFINITY);
        let mut mx = DVec3::splat(f64::NEG_INFINITY);
        for c in 0..8 {
            let v = DVec3::new(
                if c & 1 == 0 { lo.x } else { hi.x },
                if c & 2 == 0 { lo.y } else { hi.y },
                if c & 4 == 0 { lo.z } else { hi.z },
            );
            let w = self.voxel_to_world(v);
            mn = mn.min(w);
            mx = mx.max(w);
        }
        (mn.to_array(), mx.to_array())
    }
}

/// Applies a projective matrix (divides by w, as Imath's `multVecMatrix`).
#[inline]
fn project(m: &DMat4, p: DVec3) -> DVec3 {
    let v = *m * p.extend(1.0);
    v.truncate() / v.w
}

/// A camera at `eye` looking at the origin (Field3D screen space, the
/// camera looks down -Z): (screen-to-world, camera-to-world).
pub fn frustum_matrices(eye: DVec3, near: f64, far: f64, fov_y: f64) -> (DMat4, DMat4) {
    let fwd = (-eye).normalize();
    let right = fwd.cross(DVec3::Y).normalize();
    let up = right.cross(fwd);
    let cam_to_world =
        DMat4::from_cols(right.extend(0.0), up.extend(0.0), (-fwd).extend(0.0), eye.extend(1.0));
    let fy = 1.0 / (0.5 * fov_y).tan();
    let cam_to_screen = DMat4::from_cols(
        DVec4::new(fy, 0.0, 0.0, 0.0),
        DVec4::new(0.0, fy, 0.0, 0.0),
        DVec4::new(0.0, 0.0, far / (near - far), -1.0),
        DVec4::new(0.0, 0.0, near * far / (near - far), 0.0),
    );
    (cam_to_world * cam_to_screen.inverse(), cam_to_world)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// A transformed mapping sends `T(t) p` where the original sends `p`,
    /// for null, matrix (moving) and frustum (both z distributions)
    /// mappings, at sample times and between them.
    #[test]
    fn transformed_mappings_move_the_world_by_the_transform() {
        let ext = Box3i::new([0, 0, 0], [7, 5, 3]);
        let at = |t: f64| {
            DMat4::from_translation(DVec3::new(0.5 * t, 1.0, -2.0))
                * DMat4::from_scale_rotation_translation(
                    DVec3::new(2.0, 1.0, 3.0),
                    glam::DQuat::from_rotation_x(0.4 + t),
                    DVec3::ZERO,
                )
        };
        let tr = MatrixMapping::new(vec![(-0.5, at(-0.5)), (0.25, at(0.25))]).unwrap();
        let moving = Mapping::Matrix(MatrixMapping::new(vec![(-1.0, at(-1.0)), (1.0, at(1.0))]).unwrap());
        let (ss, cs) = frustum_matrices(DVec3::new(1.0, 2.0, 9.0), 1.0, 20.0, 0.6);
        let mut maps = vec![Mapping::Null, moving];
        for z in [ZDistribution::Perspective, ZDistribution::Uniform] {
            maps.push(Mapping::Frustum(FrustumMapping::new(vec![(0.0, ss, cs)], z).unwrap()));
        }
        for m in &maps {
            let placed = m.transformed(&tr, ext).unwrap();
            // Only the transform's sample times (and the mapping's) bound
            // the product exactly; check at those.
            for t in [-1.0, -0.5, 0.25, 1.0] {
                let (a, b) = (m.at(t, ext), placed.at(t, ext));
                for v in [DVec3::new(0.5, 0.5, 0.5), DVec3::new(7.0, 1.0, 3.5), DVec3::new(2.0, 5.5, 0.1)] {
                    let want = tr.local_to_world(t).transform_point3(a.voxel_to_world(v));
                    let got = b.voxel_to_world(v);
                    assert!(
                        (got - want).length() < 1e-9 * want.length().max(1.0),
                        "{m:?} t {t}: {got} vs {want}"
                    );
                    let back = b.world_to_voxel(want);
                    assert!((back - v).length() < 1e-8, "{m:?} t {t}: {back} vs {v}");
                }
            }
        }
        // A static transform of a static mapping stays static.
        let fixed = MatrixMapping::fixed(at(0.0)).unwrap();
        assert_eq!(maps[0].transformed(&fixed, ext).unwrap().time_samples(), 1);
        assert_eq!(maps[2].transformed(&fixed, ext).unwrap().time_samples(), 1);
    }

    /// Tiny voxels far from the origin are a valid placement (the old
    /// largest-entry test rejected them); a rank-deficient matrix is not.
    #[test]
    fn check_matrix_is_scale_free() {
        for (voxel, offset) in [(1e-4, 1e3), (1e4, -1e6), (1.0 / 64.0, 0.0)] {
            let m = DMat4::from_scale_rotation_translation(
                DVec3::splat(voxel),
                glam::DQuat::from_rotation_y(0.3),
                DVec3::new(offset, 2.0 * offset, -offset),
            );
            assert!(check_matrix(&m, "m").is_ok(), "voxel {voxel} at {offset}");
            assert!(check_matrix(&m.transpose(), "m").is_ok(), "transposed, voxel {voxel} at {offset}");
        }
        let flat = DMat4::from_scale(DVec3::new(1.0, 1.0, 0.0));
        assert!(check_matrix(&flat, "m").is_err());
        let nearly = DMat4::from_cols_array(&[
            1.0, 0.0, 0.0, 0.0, 1.0, 1e-15, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 5.0, 5.0, 5.0, 1.0,
        ]);
        assert!(check_matrix(&nearly, "m").is_err());
    }
}
