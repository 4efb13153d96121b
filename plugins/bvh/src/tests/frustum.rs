//! The packet frustum's node test against the single-ray slab test it stands in for: a child
//! some ray of the packet enters is never culled, and the frustum's entry bound never lies
//! beyond that ray's entry distance. Seeded random packets (coherent, spread over octants,
//! with axis-parallel and signed-zero directions, origins in box planes) against random
//! nodes (thin, flat and empty children, planes through the rays' origins).

use glam::Vec3;

use super::util::Rng;
use crate::packet::frustum::Frustum;
use crate::packet::{MAX_PACKET, Packet};
use crate::traverse_wide::WideSlab;
use crate::wide::{EMPTY_CHILD, WIDTH, WideNode};

/// A random packet of 1 to `MAX_PACKET` rays around one origin and direction.
fn packet(rng: &mut Rng) -> Box<Packet> {
    let mut p = Packet::boxed();
    let n = 1 + (rng.next_u64() % MAX_PACKET as u64) as usize;
    let o = (Vec3::new(rng.f32(), rng.f32(), rng.f32()) - 0.5) * 8.0;
    let d = rng.unit();
    // Spread: from a tight tile to rays in every octant.
    let spread = [0.0, 1e-3, 0.05, 0.3, 2.0][(rng.next_u64() % 5) as usize];
    let wobble = [0.0, 1e-4, 0.1][(rng.next_u64() % 3) as usize];
    // An axis every ray runs parallel to (a zero direction component, either sign).
    let flat = (rng.next_u64() % 6) as usize;
    for i in 0..n {
        let mut dir = d + (rng.unit() * spread);
        if flat < 3 {
            dir[flat] = if rng.next_u64().is_multiple_of(2) {
                0.0
            } else {
                -0.0
            };
        }
        if dir.length_squared() == 0.0 {
            dir = Vec3::X;
        }
        let origin = o + rng.unit() * wobble;
        let tfar = if rng.next_u64().is_multiple_of(4) {
            f32::INFINITY
        } else {
            0.5 + rng.f32() * 20.0
        };
        p.rays.set_ray(i, origin, dir, rng.f32() * 0.1, tfar);
    }
    p.finish(n);
    p
}

/// A random node: boxes of every shape near the packet, some through a ray's origin.
fn node(rng: &mut Rng, p: &Packet) -> WideNode {
    let mut n = WideNode {
        bounds: [[0.0; WIDTH]; 6],
        child: [0; WIDTH],
    };
    for l in 0..WIDTH {
        let kind = rng.next_u64() % 8;
        let (mut lo, mut hi) = if kind == 0 {
            (Vec3::INFINITY, Vec3::NEG_INFINITY)
        } else {
            let c = (Vec3::new(rng.f32(), rng.f32(), rng.f32()) - 0.5) * 16.0;
            let e =
                Vec3::new(rng.f32(), rng.f32(), rng.f32()) * [0.01, 1.0, 6.0][(kind % 3) as usize];
            (c - e, c + e)
        };
        if kind == 1 {
            // Flat on one axis.
            let a = (rng.next_u64() % 3) as usize;
            hi[a] = lo[a];
        }
        if kind >= 6 {
            // A plane through some ray's origin.
            let i = (rng.next_u64() % p.rays.n as u64) as usize;
            let a = (rng.next_u64() % 3) as usize;
            let at = p.ray(i).origin[a];
            if kind == 6 {
                lo[a] = at.min(hi[a]);
            } else {
                hi[a] = at.max(lo[a]);
            }
        }
        for a in 0..3 {
            n.bounds[2 * a][l] = lo[a];
            n.bounds[2 * a + 1][l] = hi[a];
        }
        n.child[l] = if kind == 0 { EMPTY_CHILD } else { l as u32 + 1 };
    }
    n
}

#[test]
fn frustum_never_culls_a_child_a_ray_enters() {
    let mut rng = Rng(0x5eed_f00d);
    let (mut entered, mut culled) = (0u64, 0u64);
    for trial in 0..4000 {
        let p = packet(&mut rng);
        let f = Frustum::of(&p);
        for _ in 0..8 {
            let n = node(&mut rng, &p);
            let (fmin, fbits) = f.test(&n);
            culled += u64::from(WIDTH as u32 - fbits.count_ones());
            for i in 0..p.rays.n {
                let slab = WideSlab::from_lane(&p, i);
                let (tmin, bits) = slab.enter::<false>(&n, p.rays.tfar.0[i]);
                assert_eq!(
                    bits & !fbits,
                    0,
                    "trial {trial}: ray {i} ({:?}) enters children {bits:#b}, the frustum keeps {fbits:#b}",
                    p.ray(i)
                );
                let mut b = bits;
                while b != 0 {
                    let l = b.trailing_zeros() as usize;
                    b &= b - 1;
                    entered += 1;
                    assert!(
                        fmin[l] <= tmin[l],
                        "trial {trial}: child {l}: frustum entry {} beyond ray {i}'s {}",
                        fmin[l],
                        tmin[l]
                    );
                }
            }
        }
    }
    // The cases are not vacuous: rays enter children, and the frustum culls others.
    assert!(
        entered > 10_000 && culled > 10_000,
        "{entered} entered, {culled} culled"
    );
}
