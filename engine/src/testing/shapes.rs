//! Closed meshes: a UV sphere as a soup, an icosphere as indexed vertices and faces.

use std::collections::HashMap;

use glam::Vec3;

use crate::Triangle;

/// A closed UV sphere of radius `r` around `c`: `n` rings of `2n` quads, two triangles each
/// (`4 n^2` triangles; half of those touching a pole are degenerate, two corners on it).
pub fn uv_sphere(n: usize, c: Vec3, r: f32) -> Vec<Triangle> {
    let p = |i: usize, j: usize| {
        let th = core::f32::consts::PI * i as f32 / n as f32;
        let ph = core::f32::consts::PI * j as f32 / n as f32;
        c + r * Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin())
    };
    let mut out = Vec::with_capacity(4 * n * n);
    for i in 0..n {
        for j in 0..2 * n {
            let (a, b, cc, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
            out.push([a, b, cc]);
            out.push([a, cc, d]);
        }
    }
    out
}

/// A closed icosphere of radius `r` around `c`, subdivided `levels` times (`20 * 4^levels`
/// faces): vertices and faces (shared vertices, consistent outward winding).
pub fn icosphere(levels: u32, c: Vec3, r: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5.0f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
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
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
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
    for _ in 0..levels {
        let mut mid = HashMap::new();
        let mut split = |a: u32, b: u32, v: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                v.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let (ab, bc, ca) = (
                split(a, b, &mut v),
                split(b, c, &mut v),
                split(c, a, &mut v),
            );
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    (v.into_iter().map(|p| c + r * p).collect(), f)
}

/// The corners of indexed faces: the soup of the mesh `(v, f)`.
pub fn corners(v: &[Vec3], f: &[[u32; 3]]) -> Vec<Triangle> {
    f.iter().map(|t| t.map(|i| v[i as usize])).collect()
}
