//! Diffuse shading with hard shadows: `base_colour x (ambient + (1 - ambient) N·L)` where the
//! light is visible, `base_colour x ambient` in shadow, a sky gradient where the ray missed.

use bevy_ecs::entity::EntityHashMap;
use glam::{Affine3A, Mat3, Vec3, Vec4};
use kinetrace_engine::{Hit, PlacedLight, PosedVertices, TraceResult, TriangleMesh};
use rayon::prelude::*;

/// What shading needs to know of a hit entity, borrowed from the world for one frame.
#[derive(Clone, Debug)]
pub struct ShadeObject<'a> {
    /// Triangles as vertex indices.
    pub indices: &'a [[u32; 3]],
    /// Object-space positions: the posed ones for a deforming entity, else the mesh's.
    pub positions: &'a [Vec3],
    /// Object-space normals, posed likewise, when the mesh has them.
    pub normals: Option<&'a [Vec3]>,
    /// Object to world.
    pub world_from_object: Affine3A,
    /// The inverse transpose of the linear part, for normals.
    pub normal_matrix: Mat3,
    /// Linear RGBA base colour.
    pub base_color: Vec4,
}

impl<'a> ShadeObject<'a> {
    /// The shading record of an entity with `mesh`, deformed to `posed` when it has a pose.
    pub fn new(
        mesh: &'a TriangleMesh,
        posed: Option<&'a PosedVertices>,
        world_from_object: Affine3A,
        base_color: Vec4,
    ) -> Self {
        let normal_matrix = Mat3::from(world_from_object.matrix3).inverse().transpose();
        let (positions, normals) = match PosedVertices::of(posed, mesh) {
            Some(p) => (&p.positions[..], p.normals.as_deref()),
            None => (&mesh.positions[..], mesh.normals.as_deref()),
        };
        Self {
            indices: &mesh.indices,
            positions,
            normals,
            world_from_object,
            normal_matrix,
            base_color,
        }
    }

    /// World position and unit shading normal of a hit.
    fn surface(&self, hit: &Hit) -> (Vec3, Vec3) {
        let idx = self.indices[hit.prim as usize];
        let [a, b, c] = idx.map(|i| self.positions[i as usize]);
        let w = 1.0 - hit.u - hit.v;
        let p = self
            .world_from_object
            .transform_point3(a * w + b * hit.u + c * hit.v);
        let n = match self.normals {
            Some(ns) => {
                let [i, j, k] = idx.map(|i| ns[i as usize]);
                i * w + j * hit.u + k * hit.v
            }
            None => (b - a).cross(c - a),
        };
        let n = (self.normal_matrix * n).normalize_or_zero();
        (p, n)
    }
}

/// Shading constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadingParams {
    /// Fraction of the base colour seen without direct light.
    pub ambient: f32,
    /// Sky colour at the top of the image.
    pub sky_top: Vec3,
    /// Sky colour at the bottom of the image.
    pub sky_bottom: Vec3,
    /// Keep the linear colours in [`kinetrace_engine::Framebuffer::hdr`] too (for HDR and
    /// EXR outputs).
    pub hdr: bool,
}

impl Default for ShadingParams {
    fn default() -> Self {
        Self {
            ambient: 0.12,
            sky_top: Vec3::new(0.25, 0.45, 0.8),
            sky_bottom: Vec3::new(0.8, 0.85, 0.9),
            hdr: false,
        }
    }
}

/// Linear `[0, 1]` to 8-bit sRGB.
pub fn linear_to_srgb8(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// Shades every pixel of `result` into `out` (RGBA8, row-major, row 0 at the top).
pub fn shade_pixels(
    result: &TraceResult,
    objects: &EntityHashMap<ShadeObject<'_>>,
    params: &ShadingParams,
    out: &mut Vec<[u8; 4]>,
) {
    let (w, h) = (result.width as usize, result.height as usize);
    // Each light with its shadow answers, looked up once.
    let lights: Vec<(&PlacedLight, &[bool])> = (0..result.lights.len())
        .map(|k| (&result.lights[k], result.occluded_by(k)))
        .filter(|(_, occ)| occ.len() == w * h)
        .collect();
    out.clear();
    out.resize(w * h, [0, 0, 0, 255]);
    out.par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            let s = if h > 1 {
                y as f32 / (h - 1) as f32
            } else {
                0.0
            };
            let sky = params.sky_top.lerp(params.sky_bottom, s);
            for (x, px) in row.iter_mut().enumerate() {
                let i = y * w + x;
                let rgb = match result.primary[i]
                    .and_then(|hit| objects.get(&hit.entity).map(|o| (hit, o)))
                {
                    Some((hit, obj)) => shade_hit(result, &lights, &hit, obj, i, params),
                    None => sky,
                };
                *px = [
                    linear_to_srgb8(rgb.x),
                    linear_to_srgb8(rgb.y),
                    linear_to_srgb8(rgb.z),
                    255,
                ];
            }
        });
}

/// The colour of pixel `i`, which hit `hit` on `obj`: the base colour lit by the ambient
/// fraction and, scaled by the camera's exposure, each light's irradiance times the cosine where its
/// shadow ray got through (the normal turned toward the eye).
fn shade_hit(
    result: &TraceResult,
    lights: &[(&PlacedLight, &[bool])],
    hit: &Hit,
    obj: &ShadeObject<'_>,
    i: usize,
    params: &ShadingParams,
) -> Vec3 {
    let (p, mut n) = obj.surface(hit);
    if n.dot(result.eye - p) < 0.0 {
        n = -n;
    }
    let mut direct = Vec3::ZERO;
    for &(light, occluded) in lights {
        if !occluded[i] {
            let (to, e) = light.toward(p);
            direct += e * n.dot(to).max(0.0);
        }
    }
    let base = obj.base_color.truncate();
    base * (params.ambient + (1.0 - params.ambient) * result.exposure * direct)
}

/// A map from entity to its shading record.
pub type ShadeObjects<'a> = EntityHashMap<ShadeObject<'a>>;
