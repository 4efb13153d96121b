//! The reference check of a closest hit, exact, and a relative tolerance for the
//! comparisons that are legitimately inexact (different geometry, e.g. transformed
//! instances against their world-space triangles).

use crate::geometry::{WatertightRay, intersect_watertight};
use crate::{Hit, Ray, Triangle};

/// `a` and `b` within `rel` relative difference.
pub fn close(a: f32, b: f32, rel: f32) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-30)
}

/// The `t` at which the watertight test has `ray` meet `tri` within the ray's range: the
/// default `t_on` of [`check_closest`].
pub fn watertight_t(ray: &Ray, tri: &Triangle) -> Option<f32> {
    let wr = WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar);
    intersect_watertight(&wr, tri).map(|h| h.0)
}

/// Checks the closest hit `got` of `ray` among `tris` against the reference `want`,
/// exactly: both miss, or both hit with `t` equal bit for bit and either on the same
/// triangle with `u`, `v` equal bit for bit, or on another triangle that the ray meets at
/// exactly that `t` under `t_on` (a tie: either may be reported). `t_on` is the triangle
/// test the structure was built for ([`watertight_t`] unless it says otherwise).
pub fn check_closest(
    tris: &[Triangle],
    ray: &Ray,
    got: Option<Hit>,
    want: Option<Hit>,
    t_on: impl Fn(&Ray, &Triangle) -> Option<f32>,
) -> Result<(), String> {
    let (g, w) = match (got, want) {
        (None, None) => return Ok(()),
        (Some(g), Some(w)) => (g, w),
        (Some(g), None) => return Err(format!("{ray:?}: got {g:?}, reference misses")),
        (None, Some(w)) => return Err(format!("{ray:?}: got a miss, reference {w:?}")),
    };
    if g.t.to_bits() != w.t.to_bits() {
        return Err(format!(
            "{ray:?}: t differs ({:e} vs {:e}): got {g:?}, reference {w:?}",
            g.t, w.t
        ));
    }
    if g.prim == w.prim {
        if (g.u.to_bits(), g.v.to_bits()) != (w.u.to_bits(), w.v.to_bits()) {
            return Err(format!(
                "{ray:?}: barycentrics differ on prim {}: got {g:?}, reference {w:?}",
                g.prim
            ));
        }
        return Ok(());
    }
    let Some(tri) = tris.get(g.prim as usize) else {
        return Err(format!(
            "{ray:?}: got prim {} of {} triangles: got {g:?}, reference {w:?}",
            g.prim,
            tris.len()
        ));
    };
    match t_on(ray, tri) {
        Some(t) if t.to_bits() == w.t.to_bits() => Ok(()),
        t => Err(format!(
            "{ray:?}: prim {} vs reference prim {} without a tie (the ray meets {} at {t:?}): \
             got {g:?}, reference {w:?}",
            g.prim, w.prim, g.prim
        )),
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;

    /// Two copies of one triangle at `z = 1` (a tie for `+z` rays) and one at `z = 2`.
    fn tris() -> Vec<Triangle> {
        let t = [
            Vec3::new(-1.0, -1.0, 1.0),
            Vec3::new(1.0, -1.0, 1.0),
            Vec3::new(0.0, 1.0, 1.0),
        ];
        vec![t, t, t.map(|p| p + Vec3::Z)]
    }

    fn hit(tris: &[Triangle], ray: &Ray, prim: u32) -> Hit {
        let wr = WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar);
        let (t, u, v) = intersect_watertight(&wr, &tris[prim as usize]).expect("a hit");
        Hit::soup(t, u, v, prim)
    }

    #[test]
    fn accepts_equal_hits_ties_and_misses() {
        let (tris, ray) = (tris(), Ray::infinite(Vec3::new(0.1, 0.2, 0.0), Vec3::Z));
        let h = hit(&tris, &ray, 0);
        assert_eq!(check_closest(&tris, &ray, None, None, watertight_t), Ok(()));
        assert_eq!(
            check_closest(&tris, &ray, Some(h), Some(h), watertight_t),
            Ok(())
        );
        let tie = hit(&tris, &ray, 1);
        assert_eq!(
            check_closest(&tris, &ray, Some(tie), Some(h), watertight_t),
            Ok(())
        );
    }

    #[test]
    fn rejects_any_difference() {
        let (tris, ray) = (tris(), Ray::infinite(Vec3::new(0.1, 0.2, 0.0), Vec3::Z));
        let h = hit(&tris, &ray, 0);
        let bit = |x: f32| f32::from_bits(x.to_bits() ^ 1);
        let wrong = [
            (Some(h), None, "reference misses"),
            (None, Some(h), "got a miss"),
            (Some(Hit { t: bit(h.t), ..h }), Some(h), "t differs"),
            (
                Some(Hit { u: bit(h.u), ..h }),
                Some(h),
                "barycentrics differ",
            ),
            (
                Some(Hit { v: bit(h.v), ..h }),
                Some(h),
                "barycentrics differ",
            ),
            // The farther triangle, reported at the closer one's `t`: no tie.
            (Some(Hit { prim: 2, ..h }), Some(h), "without a tie"),
            (Some(Hit { prim: 9, ..h }), Some(h), "of 3 triangles"),
        ];
        for (got, want, why) in wrong {
            let e = check_closest(&tris, &ray, got, want, watertight_t).unwrap_err();
            assert!(e.contains(why), "{got:?} vs {want:?}: {e}");
        }
        // A different `t_on` that puts no triangle on the ray breaks the tie.
        let tie = hit(&tris, &ray, 1);
        let e = check_closest(&tris, &ray, Some(tie), Some(h), |_: &Ray, _: &Triangle| {
            None
        });
        assert!(e.unwrap_err().contains("without a tie"));
    }

    #[test]
    fn close_is_relative() {
        assert!(close(1.0, 1.0 + 1e-6, 1e-5) && !close(1.0, 1.0 + 1e-4, 1e-5));
        assert!(close(1e6, 1e6 + 1.0, 1e-5) && close(0.0, 0.0, 1e-9));
    }
}
