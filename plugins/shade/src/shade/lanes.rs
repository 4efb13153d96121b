//! A row of samples in structure-of-arrays form, so that the lighting (normalising, each
//! light's irradiance and cosine, the shadow answers) runs as loops over plain `f32` slices
//! that LLVM vectorises, compiled per instruction set through `simd::dispatch`.

use glam::Vec3;
use kinetrace_engine::simd::{Isa, SimdTask};
use kinetrace_engine::{LightKind, PlacedLight};

/// Per-sample values of one row, by component.
#[derive(Default)]
pub(crate) struct RowLanes {
    /// World positions of the hits.
    pub p: [Vec<f32>; 3],
    /// Shading normals (not unit until [`RowLight::run`] makes them so; zero on a miss).
    pub n: [Vec<f32>; 3],
    /// Linear albedo (zero on a miss).
    pub albedo: [Vec<f32>; 3],
    /// Linear colour added after lighting: emission on a hit, the sky on a miss.
    pub add: [Vec<f32>; 3],
    /// Sum of the lights' irradiance times the cosine.
    pub direct: [Vec<f32>; 3],
}

impl RowLanes {
    /// Room for `n` samples (written by [`RowLanes::fill`]; the lights' sums are cleared by
    /// [`RowLight::run`]).
    fn reset(&mut self, n: usize) {
        for v in self
            .p
            .iter_mut()
            .chain(&mut self.n)
            .chain(&mut self.albedo)
            .chain(&mut self.add)
            .chain(&mut self.direct)
        {
            v.resize(n, 0.0);
        }
    }

    /// Writes every sample of the row: `sample(x)` gives its position, normal, albedo and
    /// added colour (a miss: zero, zero, zero and the sky).
    #[inline(always)]
    pub fn fill(&mut self, n: usize, mut sample: impl FnMut(usize) -> [Vec3; 4]) {
        self.reset(n);
        let [px, py, pz] = &mut self.p;
        let [nx, ny, nz] = &mut self.n;
        let [ar, ag, ab] = &mut self.albedo;
        let [er, eg, eb] = &mut self.add;
        // Slices of exactly `n`, so that the stores below need no bounds checks.
        let (px, py, pz) = (&mut px[..n], &mut py[..n], &mut pz[..n]);
        let (nx, ny, nz) = (&mut nx[..n], &mut ny[..n], &mut nz[..n]);
        let (ar, ag, ab) = (&mut ar[..n], &mut ag[..n], &mut ab[..n]);
        let (er, eg, eb) = (&mut er[..n], &mut eg[..n], &mut eb[..n]);
        for x in 0..n {
            let [p, nrm, albedo, add] = sample(x);
            (px[x], py[x], pz[x]) = (p.x, p.y, p.z);
            (nx[x], ny[x], nz[x]) = (nrm.x, nrm.y, nrm.z);
            (ar[x], ag[x], ab[x]) = (albedo.x, albedo.y, albedo.z);
            (er[x], eg[x], eb[x]) = (add.x, add.y, add.z);
        }
    }
}

/// The lighting of one row: the normals made unit and turned toward the eye, each light's
/// irradiance times the cosine where its shadow ray got through, then
/// `albedo x (ambient + (1 - ambient) x exposure x direct) + add`, into `out`.
pub(crate) struct RowLight<'r> {
    pub lanes: &'r mut RowLanes,
    /// Each light with its shadow answers for this row's samples.
    pub lights: &'r [(&'r PlacedLight, &'r [bool])],
    pub eye: Vec3,
    pub ambient: f32,
    pub exposure: f32,
    pub out: &'r mut [Vec3],
}

impl SimdTask for RowLight<'_> {
    type Out = ();

    #[inline(always)]
    fn run<S: Isa>(self) {
        let Self {
            lanes,
            lights,
            eye,
            ambient,
            exposure,
            out,
        } = self;
        let n = out.len();
        let [px, py, pz] = &lanes.p;
        let [nx, ny, nz] = &mut lanes.n;
        let (px, py, pz) = (&px[..n], &py[..n], &pz[..n]);
        let (nx, ny, nz) = (&mut nx[..n], &mut ny[..n], &mut nz[..n]);
        for x in 0..n {
            let len2 = nx[x] * nx[x] + ny[x] * ny[x] + nz[x] * nz[x];
            let inv = if len2 > 0.0 { 1.0 / len2.sqrt() } else { 0.0 };
            let facing =
                nx[x] * (eye.x - px[x]) + ny[x] * (eye.y - py[x]) + nz[x] * (eye.z - pz[x]);
            let s = if facing < 0.0 { -inv } else { inv };
            nx[x] *= s;
            ny[x] *= s;
            nz[x] *= s;
        }
        let [dr, dg, db] = &mut lanes.direct;
        let (dr, dg, db) = (&mut dr[..n], &mut dg[..n], &mut db[..n]);
        dr.fill(0.0);
        dg.fill(0.0);
        db.fill(0.0);
        for &(light, occluded) in lights {
            let occluded = &occluded[..n];
            let l = &light.light;
            let color = l.color;
            if l.kind == LightKind::Directional {
                let to = -light.direction;
                let e = color * l.intensity;
                for x in 0..n {
                    let c = (nx[x] * to.x + ny[x] * to.y + nz[x] * to.z).max(0.0);
                    let c = if occluded[x] { 0.0 } else { c };
                    dr[x] += e.x * c;
                    dg[x] += e.y * c;
                    db[x] += e.z * c;
                }
                continue;
            }
            let at = light.position;
            // The range window and the spot cone as `PlacedLight::toward` has them.
            let inv_range2 = l.range.filter(|&r| r > 0.0).map_or(0.0, |r| 1.0 / (r * r));
            let (cone, cos_outer, scale) = match l.kind {
                LightKind::Spot {
                    inner_cone,
                    outer_cone,
                } => {
                    let (cos_outer, cos_inner) = (outer_cone.cos(), inner_cone.cos());
                    (true, cos_outer, 1.0 / (cos_inner - cos_outer).max(1e-3))
                }
                _ => (false, 0.0, 0.0),
            };
            let axis = light.direction;
            for x in 0..n {
                let (vx, vy, vz) = (at.x - px[x], at.y - py[x], at.z - pz[x]);
                let d2 = (vx * vx + vy * vy + vz * vz).max(f32::MIN_POSITIVE);
                let inv_d = 1.0 / d2.sqrt();
                let (tx, ty, tz) = (vx * inv_d, vy * inv_d, vz * inv_d);
                let mut e = l.intensity / d2;
                if inv_range2 > 0.0 {
                    let q = d2 * inv_range2;
                    e *= (1.0 - q * q).clamp(0.0, 1.0);
                }
                if cone {
                    let a = ((-(axis.x * tx + axis.y * ty + axis.z * tz) - cos_outer) * scale)
                        .clamp(0.0, 1.0);
                    e *= a * a;
                }
                let c = (nx[x] * tx + ny[x] * ty + nz[x] * tz).max(0.0) * e;
                let c = if occluded[x] { 0.0 } else { c };
                dr[x] += color.x * c;
                dg[x] += color.y * c;
                db[x] += color.z * c;
            }
        }
        let k = (1.0 - ambient) * exposure;
        let [ar, ag, ab] = &lanes.albedo;
        let [er, eg, eb] = &lanes.add;
        for x in 0..n {
            out[x] = Vec3::new(
                ar[x] * (ambient + k * dr[x]) + er[x],
                ag[x] * (ambient + k * dg[x]) + eg[x],
                ab[x] * (ambient + k * db[x]) + eb[x],
            );
        }
    }
}
