//! Watertightness (Woop, Benthin and Wald 2013): rays aimed exactly at shared edges and at
//! vertices of closed meshes, from outside, must all hit. Only targets whose surrounding
//! faces all face the origin are used, so that every ray really enters the surface there
//! (an edge on the silhouette may be missed legitimately).

use std::collections::HashMap;

use glam::Vec3;
use kinetrace_engine::{Intersector, Ray, TraversalStats};

use super::util::{Rng, corners, icosphere};
use crate::{Bvh, BvhSettings};

/// Faces around each edge and each vertex.
struct Adjacency {
    edges: Vec<((u32, u32), Vec<usize>)>,
    vertex_faces: Vec<Vec<usize>>,
    /// Vertices on an edge that does not have exactly two faces (a hole's rim).
    boundary: Vec<bool>,
}

fn adjacency(v: &[Vec3], f: &[[u32; 3]]) -> Adjacency {
    let mut edges: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    let mut vertex_faces = vec![Vec::new(); v.len()];
    for (k, t) in f.iter().enumerate() {
        for i in 0..3 {
            let (a, b) = (t[i], t[(i + 1) % 3]);
            edges.entry((a.min(b), a.max(b))).or_default().push(k);
            vertex_faces[t[i] as usize].push(k);
        }
    }
    let mut boundary = vec![false; v.len()];
    for ((a, b), fs) in &edges {
        if fs.len() != 2 {
            boundary[*a as usize] = true;
            boundary[*b as usize] = true;
        }
    }
    let mut edges: Vec<_> = edges.into_iter().filter(|(_, fs)| fs.len() == 2).collect();
    edges.sort_unstable_by_key(|(e, _)| *e);
    Adjacency {
        edges,
        vertex_faces,
        boundary,
    }
}

fn faces_origin(v: &[Vec3], t: [u32; 3], o: Vec3) -> bool {
    let [a, b, c] = t.map(|i| v[i as usize]);
    let n = (b - a).cross(c - a);
    let to = o - (a + b + c) / 3.0;
    n.dot(to) > 1e-2 * n.length() * to.length()
}

/// Shoots `rays` rays at edge points and vertices of the closed mesh `(v, f)`; returns the
/// misses.
fn misses(v: &[Vec3], f: &[[u32; 3]], rays: usize, seed: u64) -> usize {
    let tris = corners(v, f);
    let bvh = Bvh::build(&tris, &BvhSettings::default());
    bvh.validate_against(&tris).unwrap();
    let adj = adjacency(v, f);
    let b = bvh.bounds();
    let (center, radius) = (b.center(), b.diagonal());
    let mut rng = Rng(seed);
    let mut stats = TraversalStats::default();
    let (mut shot, mut missed) = (0, 0);
    while shot < rays {
        let o = center + radius * rng.unit();
        let target = if shot % 3 == 2 {
            let k = (rng.next_u64() % v.len() as u64) as usize;
            let fs = &adj.vertex_faces[k];
            if fs.is_empty() || adj.boundary[k] || !fs.iter().all(|&i| faces_origin(v, f[i], o)) {
                continue;
            }
            v[k]
        } else {
            let ((a, bb), fs) = &adj.edges[(rng.next_u64() % adj.edges.len() as u64) as usize];
            if !fs.iter().all(|&i| faces_origin(v, f[i], o)) {
                continue;
            }
            let (va, vb) = (v[*a as usize], v[*bb as usize]);
            va + rng.f32() * (vb - va)
        };
        shot += 1;
        let ray = Ray::infinite(o, target - o);
        let hit = bvh.intersect(&ray, &mut stats);
        let occluded = bvh.occluded(&ray, &mut stats);
        if hit.is_none() || !occluded {
            missed += 1;
        }
    }
    missed
}

/// The surface of the cube `[-1, 1]^3` as an `n x n` grid of quads per face, shared
/// vertices, outward winding. Coordinates are exact (n a power of two).
fn cube_grid(n: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut index: HashMap<[i32; 3], u32> = HashMap::new();
    let mut v = Vec::new();
    let mut f = Vec::new();
    let mut id = |p: [i32; 3], v: &mut Vec<Vec3>| {
        *index.entry(p).or_insert_with(|| {
            v.push(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) * (2.0 / n as f32) - Vec3::ONE);
            v.len() as u32 - 1
        })
    };
    let n = n as i32;
    for axis in 0..3 {
        for side in [0, n] {
            let (ua, va) = ((axis + 1) % 3, (axis + 2) % 3);
            for i in 0..n {
                for j in 0..n {
                    let corner = |di: i32, dj: i32| {
                        let mut p = [0; 3];
                        p[axis] = side;
                        p[ua] = i + di;
                        p[va] = j + dj;
                        p
                    };
                    let q = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)]
                        .map(|p| id(p, &mut v));
                    let (mut t0, mut t1) = ([q[0], q[1], q[2]], [q[0], q[2], q[3]]);
                    // Winding: the normal points away from the centre.
                    let [a, b, c] = t0.map(|k| v[k as usize]);
                    if (b - a).cross(c - a).dot(a) < 0.0 {
                        t0.swap(1, 2);
                        t1.swap(1, 2);
                    }
                    f.push(t0);
                    f.push(t1);
                }
            }
        }
    }
    (v, f)
}

#[test]
fn no_ray_slips_through_an_icosphere() {
    let (v, f) = icosphere(5, Vec3::new(0.3, -0.2, 0.1), 1.7);
    assert_eq!(f.len(), 20480);
    assert_eq!(misses(&v, &f, 100_000, 1), 0);
}

#[test]
fn no_ray_slips_through_a_cube_grid() {
    let (v, f) = cube_grid(32);
    assert_eq!(misses(&v, &f, 100_000, 2), 0);
}

#[test]
fn no_ray_slips_through_the_bunny() {
    // The bunny is bundled: a missing or unreadable file is a failure, not a skip.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/bunny.glb");
    let (doc, buffers, _) =
        gltf::import(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut best: (Vec<Vec3>, Vec<[u32; 3]>) = (Vec::new(), Vec::new());
    for mesh in doc.meshes() {
        let (mut v, mut f) = (Vec::new(), Vec::new());
        for p in mesh.primitives() {
            let r = p.reader(|b| Some(&buffers[b.index()]));
            let base = v.len() as u32;
            v.extend(r.read_positions().into_iter().flatten().map(Vec3::from));
            if let Some(ix) = r.read_indices() {
                let ix: Vec<u32> = ix.into_u32().collect();
                f.extend(
                    ix.chunks_exact(3)
                        .map(|c| [c[0] + base, c[1] + base, c[2] + base]),
                );
            }
        }
        if f.len() > best.1.len() {
            best = (v, f);
        }
    }
    assert!(
        best.1.len() > 20_000,
        "the bunny's mesh: {} faces",
        best.1.len()
    );
    let adj = adjacency(&best.0, &best.1);
    eprintln!(
        "bunny: {} faces, {} rim vertices",
        best.1.len(),
        adj.boundary.iter().filter(|&&b| b).count()
    );
    assert_eq!(misses(&best.0, &best.1, 100_000, 3), 0);
}
