//! The alpha mask of one mesh under one masked material: what the structures ask, at a
//! candidate hit, to know whether the ray goes on through.

use std::sync::Arc;

use glam::Vec2;

use crate::material::{AlphaMode, TextureRef, TraceMaterial};
use crate::scene::{PosedVertices, TriangleMesh};

/// Where a masked mesh has holes: its alpha (the base colour factor's, times its texture's
/// at the point, times the vertex colours') compared with the material's cutoff, at any
/// triangle and barycentrics. Built once per mesh and material; the shading computes alpha
/// the same way, so what is drawn and what rays pass through agree.
#[derive(Debug, Clone)]
pub struct AlphaMask {
    /// Alpha below this is a hole.
    cutoff: f32,
    /// The base colour factor's alpha.
    factor: f32,
    /// The base colour texture, with each triangle's corners' coordinates in its set.
    texture: Option<(TextureRef, Arc<[[Vec2; 3]]>)>,
    /// Each triangle's corners' vertex colour alpha (`COLOR_0`), when the mesh has colours.
    vertex_alpha: Option<Arc<[[f32; 3]]>>,
    /// Made from a pose's texture coordinates rather than the mesh's.
    from_pose: bool,
}

impl AlphaMask {
    /// The mask of `mesh` drawn with `material`, or `None` when the material is opaque.
    /// A texture whose coordinate set the mesh lacks is left out (sampled as opaque), as the
    /// shading leaves it out.
    pub fn new(mesh: &TriangleMesh, material: &TraceMaterial) -> Option<Self> {
        Self::posed(mesh, None, material)
    }

    /// [`Self::new`] with the texture coordinates as `posed` has them (a morph target may
    /// move them), as the shading samples them.
    pub fn posed(
        mesh: &TriangleMesh,
        posed: Option<&PosedVertices>,
        material: &TraceMaterial,
    ) -> Option<Self> {
        let AlphaMode::Mask { cutoff } = material.alpha else {
            return None;
        };
        let mut from_pose = false;
        let texture = material.base_color_texture.as_ref().and_then(|t| {
            let set = PosedVertices::tex_coords_of(posed, mesh, t.tex_coord as usize)?;
            // The pose's set unless it is the mesh's own.
            from_pose = !std::ptr::eq(set, mesh.tex_coords[t.tex_coord as usize].as_slice());
            let corners = mesh
                .indices
                .iter()
                .map(|tri| tri.map(|k| set[k as usize]))
                .collect();
            Some((t.clone(), corners))
        });
        let vertex_alpha = mesh.colors.as_ref().map(|c| {
            mesh.indices
                .iter()
                .map(|tri| tri.map(|k| c[k as usize].w))
                .collect()
        });
        Some(Self {
            cutoff,
            factor: material.base_color.w,
            texture,
            vertex_alpha,
            from_pose,
        })
    }

    /// True when the mask was made from a pose's texture coordinates (so a pose that stops
    /// moving them makes it stale).
    pub fn from_pose(&self) -> bool {
        self.from_pose
    }

    /// The alpha at barycentrics `(u, v)` of triangle `prim` (of the mesh's own order).
    #[inline]
    pub fn alpha(&self, prim: u32, u: f32, v: f32) -> f32 {
        let w = 1.0 - u - v;
        let mut a = self.factor;
        if let Some(corners) = &self.vertex_alpha {
            let [x, y, z] = corners[prim as usize];
            a *= x * w + y * u + z * v;
        }
        if let Some((texture, corners)) = &self.texture {
            let [x, y, z] = corners[prim as usize];
            a *= texture.sample(x * w + y * u + z * v).w;
        }
        a
    }

    /// True when a ray stops at `(u, v)` of triangle `prim`: alpha at or above the cutoff.
    #[inline]
    pub fn is_opaque(&self, prim: u32, u: f32, v: f32) -> bool {
        self.alpha(prim, u, v) >= self.cutoff
    }
}
