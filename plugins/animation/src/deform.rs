//! Vertex deformation without the ECS: morph targets, then linear blend skinning, as glTF 2.0
//! §3.7.2.2 ("Morph Targets") and §3.7.3 ("Skins") define them.
//!
//! - **Morph**: `p = base + Σ_k w_k Δp_k`, `n = normalize(base_n + Σ_k w_k Δn_k)`; targets
//!   with weight 0 cost nothing.
//! - **Skin**: `p' = M p` with `M = Σ_i w_i J_i`, summed over every `JOINTS_n`/`WEIGHTS_n`
//!   set, each joint matrix `J_i` already holding `joint_world · inverse_bind` (and whatever
//!   space change the caller folds in). Weights are used as stored, not renormalised, as the
//!   reference harness does (the specification asks files for weights that sum to 1).
//! - **Normals** of a skinned vertex are transformed by the cofactor matrix of the blended
//!   `M` (its inverse transpose times `det M`, with the sign of `det M` restored) and then
//!   normalised. That is exact for any blend, including non-uniform scale and the shear that
//!   blending two rotations produces, and costs three cross products: no per-vertex inverse.
//!
//! Per-vertex arithmetic is `f32` (the reference harness's too); the callers compute the joint
//! matrices in `f64`. Large meshes are split into chunks posed in parallel with rayon.

use glam::{Affine3A, Mat3A, Vec2, Vec3, Vec3A};
use kinetrace_engine::{PosedVertices, TriangleMesh};
use rayon::prelude::*;

use crate::AnimationError;

/// Vertices per parallel chunk; meshes with no more are posed on the calling thread.
// PERF: handing work to rayon's sleeping workers from the (non-rayon) schedule thread costs
// more than posing a benchmark mesh (with the reference harness's 4096, marbles and explode
// were slower in parallel); 16,384 keeps them serial and splits only meshes where a chunk
// is worth the hand-off (measured in ee60ba2).
pub const POSE_CHUNK: usize = 16_384;

/// One `JOINTS_n`/`WEIGHTS_n` pair: four joint indices and four weights per vertex.
pub type JointSet = (Vec<[u16; 4]>, Vec<[f32; 4]>);

/// Per-vertex joint indices and weights of a skinned primitive: `sets` groups of four
/// (`JOINTS_0`/`WEIGHTS_0`, `JOINTS_1`/`WEIGHTS_1`, ...), vertex after vertex, so vertex `v`'s
/// groups are `joints()[v * sets .. (v + 1) * sets]`.
///
/// ```
/// use kinetrace_animation::JointInfluences;
///
/// let set0 = (vec![[0, 1, 0, 0]], vec![[0.25, 0.75, 0.0, 0.0]]);
/// let influences = JointInfluences::new(vec![set0]).unwrap();
/// assert_eq!((influences.vertex_count(), influences.max_joint()), (1, Some(1)));
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointInfluences {
    sets: usize,
    joints: Vec<[u16; 4]>,
    weights: Vec<[f32; 4]>,
    max_joint: Option<u16>,
}

impl JointInfluences {
    /// Interleaves the sets `(JOINTS_n, WEIGHTS_n)`, one entry per vertex each.
    ///
    /// Fails when a set's joints and weights do not both have the vertex count of set 0, or
    /// a weight is not finite.
    pub fn new(sets: Vec<JointSet>) -> Result<Self, AnimationError> {
        let vertices = sets.first().map_or(0, |(j, _)| j.len());
        for (set, (joints, weights)) in sets.iter().enumerate() {
            if joints.len() != vertices || weights.len() != vertices {
                return Err(AnimationError::InfluenceCount {
                    set,
                    joints: joints.len(),
                    weights: weights.len(),
                    vertices,
                });
            }
            if let Some(vertex) = weights
                .iter()
                .position(|w| !w.iter().all(|w| w.is_finite()))
            {
                return Err(AnimationError::NonFiniteWeight { set, vertex });
            }
        }
        let count = sets.len();
        let mut joints = Vec::with_capacity(vertices * count);
        let mut weights = Vec::with_capacity(vertices * count);
        for v in 0..vertices {
            for (j, w) in &sets {
                joints.push(j[v]);
                weights.push(w[v]);
            }
        }
        let max_joint = joints.iter().flatten().copied().max();
        Ok(Self {
            sets: count,
            joints,
            weights,
            max_joint,
        })
    }

    /// Groups of four influences per vertex.
    pub fn sets(&self) -> usize {
        self.sets
    }

    /// Vertices described.
    pub fn vertex_count(&self) -> usize {
        self.joints.len().checked_div(self.sets).unwrap_or(0)
    }

    /// Joint indices (into the skin's joint list), `sets` groups per vertex.
    pub fn joints(&self) -> &[[u16; 4]] {
        &self.joints
    }

    /// Weights, `sets` groups per vertex, parallel to [`Self::joints`].
    pub fn weights(&self) -> &[[f32; 4]] {
        &self.weights
    }

    /// The largest joint index used (also by zero weights), `None` without vertices.
    pub fn max_joint(&self) -> Option<u16> {
        self.max_joint
    }
}

/// One morph target of a primitive: per-vertex deltas (glTF `primitive.targets[k]`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MorphTarget {
    /// `POSITION` displacements, one per vertex, when the target moves vertices.
    pub positions: Option<Vec<Vec3>>,
    /// `NORMAL` displacements, one per vertex, when the target bends normals.
    pub normals: Option<Vec<Vec3>>,
    /// `TEXCOORD_n` displacements by set (`n` at index `n`), one per vertex, for the sets
    /// the target moves (`None` for the others).
    pub tex_coords: Vec<Option<Vec<Vec2>>>,
}

impl MorphTarget {
    /// Checks that every delta list has `vertices` entries, all finite; `target` is this
    /// target's index, for the error.
    pub fn check(&self, target: usize, vertices: usize) -> Result<(), AnimationError> {
        let lists = [("POSITION", &self.positions), ("NORMAL", &self.normals)];
        for (attribute, deltas) in lists {
            let Some(deltas) = deltas else { continue };
            let finite = deltas.iter().position(|d| !d.is_finite());
            check_deltas(target, attribute, deltas.len(), finite, vertices)?;
        }
        for deltas in self.tex_coords.iter().flatten() {
            let finite = deltas.iter().position(|d| !d.is_finite());
            check_deltas(target, "TEXCOORD", deltas.len(), finite, vertices)?;
        }
        Ok(())
    }

    /// The delta lists' lengths only (what [`Deformation::check`] checks each frame).
    fn check_counts(&self, target: usize, vertices: usize) -> Result<(), AnimationError> {
        let lists = [("POSITION", &self.positions), ("NORMAL", &self.normals)];
        let counts = lists
            .into_iter()
            .filter_map(|(a, d)| Some((a, d.as_ref()?.len())))
            .chain(
                self.tex_coords
                    .iter()
                    .flatten()
                    .map(|d| ("TEXCOORD", d.len())),
            );
        for (attribute, count) in counts {
            check_deltas(target, attribute, count, None, vertices)?;
        }
        Ok(())
    }
}

/// A delta list of `count` entries (the first non-finite one at `non_finite`) fits a mesh of
/// `vertices` vertices.
fn check_deltas(
    target: usize,
    attribute: &'static str,
    count: usize,
    non_finite: Option<usize>,
    vertices: usize,
) -> Result<(), AnimationError> {
    if count != vertices {
        return Err(AnimationError::MorphTargetCount {
            target,
            attribute,
            count,
            vertices,
        });
    }
    match non_finite {
        Some(vertex) => Err(AnimationError::NonFiniteDelta {
            target,
            attribute,
            vertex,
        }),
        None => Ok(()),
    }
}

/// Morph targets with their current weights (weights past the targets, or targets past the
/// weights, are ignored).
#[derive(Clone, Copy, Debug)]
pub struct Morph<'a> {
    /// The primitive's targets.
    pub targets: &'a [MorphTarget],
    /// Their weights (glTF `weights`: animated, else `node.weights`, else `mesh.weights`).
    pub weights: &'a [f32],
}

/// Joint influences with the joint matrices of this frame.
#[derive(Clone, Copy, Debug)]
pub struct Skinning<'a> {
    /// Per-vertex joints and weights.
    pub influences: &'a JointInfluences,
    /// One matrix per joint of the skin: the space the output is wanted in, from the bind
    /// space (`output_from_world · joint_world · inverse_bind`).
    pub joint_matrices: &'a [Affine3A],
}

/// What happens to a mesh's vertices: an optional morph, then an optional skin.
#[derive(Clone, Copy, Debug, Default)]
pub struct Deformation<'a> {
    /// Morph targets and weights, applied first.
    pub morph: Option<Morph<'a>>,
    /// Skinning, applied to the morphed vertices.
    pub skin: Option<Skinning<'a>>,
}

/// A target in use: its weight and deltas.
struct ActiveTarget<'a> {
    weight: f32,
    positions: Option<&'a [Vec3]>,
    normals: Option<&'a [Vec3]>,
    tex_coords: &'a [Option<Vec<Vec2>>],
}

impl<'a> Deformation<'a> {
    /// Checks that the inputs fit a mesh of `vertices` vertices: influences and targets of
    /// that length, joint indices below the number of joint matrices.
    pub fn check(&self, vertices: usize) -> Result<(), AnimationError> {
        if let Some(skin) = &self.skin {
            let found = skin.influences.vertex_count();
            if found != vertices {
                return Err(AnimationError::VertexCount {
                    what: "joint influences",
                    found,
                    expected: vertices,
                });
            }
            let joints = skin.joint_matrices.len();
            if let Some(joint) = skin
                .influences
                .max_joint()
                .filter(|&j| usize::from(j) >= joints)
            {
                return Err(AnimationError::JointOutOfRange { joint, joints });
            }
        }
        for (target, t) in self.morph.iter().flat_map(|m| m.targets.iter()).enumerate() {
            t.check_counts(target, vertices)?;
        }
        Ok(())
    }

    /// Poses `base` into `out` (resized to the mesh; normals kept when `base` has them, one
    /// per vertex). Fails, leaving `out` untouched, when [`Self::check`] does.
    pub fn apply(
        &self,
        base: &TriangleMesh,
        out: &mut PosedVertices,
    ) -> Result<(), AnimationError> {
        let n = base.positions.len();
        self.check(n)?;
        let base_normals = base.normals.as_deref().filter(|normals| normals.len() == n);
        let active = self.active_targets();
        let chunk = Chunk {
            base: &base.positions,
            base_normals,
            active: &active,
            skin: self.skin.as_ref(),
        };
        out.positions.resize(n, Vec3::ZERO);
        let normals = match base_normals {
            Some(_) => {
                let normals = out.normals.get_or_insert_with(Vec::new);
                normals.resize(n, Vec3::ZERO);
                Some(normals.as_mut_slice())
            }
            None => {
                out.normals = None;
                None
            }
        };
        for_chunks(&mut out.positions, normals, |start, p, n| {
            chunk.pose(start, p, n)
        });
        pose_tex_coords(&active, base, &mut out.tex_coords);
        Ok(())
    }

    fn active_targets(&self) -> Vec<ActiveTarget<'a>> {
        let Some(morph) = self.morph else {
            return Vec::new();
        };
        morph
            .targets
            .iter()
            .zip(morph.weights)
            .filter(|&(t, &w)| {
                w != 0.0
                    && (t.positions.is_some() || t.normals.is_some() || !t.tex_coords.is_empty())
            })
            .map(|(t, &weight)| ActiveTarget {
                weight,
                positions: t.positions.as_deref(),
                normals: t.normals.as_deref(),
                tex_coords: &t.tex_coords,
            })
            .collect()
    }
}

/// Each texture coordinate set some active target moves: the mesh's plus each target's
/// weighted deltas, target by target (skins do not move texture coordinates); `None` for the
/// others.
fn pose_tex_coords(
    active: &[ActiveTarget<'_>],
    base: &TriangleMesh,
    out: &mut Vec<Option<Vec<Vec2>>>,
) {
    out.resize(base.tex_coords.len(), None);
    for (set, (posed, own)) in out.iter_mut().zip(&base.tex_coords).enumerate() {
        let mut moving = active
            .iter()
            .filter_map(|t| Some((t.tex_coords.get(set)?.as_deref()?, t.weight)))
            .peekable();
        if moving.peek().is_none() {
            *posed = None;
            continue;
        }
        let uvs = posed.get_or_insert_with(Vec::new);
        uvs.clear();
        uvs.extend_from_slice(own);
        for (d, w) in moving {
            for (uv, d) in uvs.iter_mut().zip(d) {
                *uv += *d * w;
            }
        }
    }
}

/// A chunk to pose: its first vertex, its positions and normals.
type Piece<'a> = (usize, &'a mut [Vec3], Option<&'a mut [Vec3]>);

/// Runs `pose(first_vertex, positions, normals)` over [`POSE_CHUNK`]-sized pieces, in
/// parallel when there is more than one.
fn for_chunks(
    positions: &mut [Vec3],
    normals: Option<&mut [Vec3]>,
    pose: impl Fn(usize, &mut [Vec3], Option<&mut [Vec3]>) + Sync,
) {
    if positions.len() <= POSE_CHUNK {
        return pose(0, positions, normals);
    }
    let mut pieces: Vec<Piece<'_>> = Vec::new();
    let mut normal_chunks = normals.map(|n| n.chunks_mut(POSE_CHUNK));
    for (i, p) in positions.chunks_mut(POSE_CHUNK).enumerate() {
        let n = normal_chunks.as_mut().and_then(Iterator::next);
        pieces.push((i * POSE_CHUNK, p, n));
    }
    pieces
        .into_par_iter()
        .for_each(|(start, p, n)| pose(start, p, n));
}

/// Everything one chunk reads.
struct Chunk<'a> {
    base: &'a [Vec3],
    base_normals: Option<&'a [Vec3]>,
    active: &'a [ActiveTarget<'a>],
    skin: Option<&'a Skinning<'a>>,
}

impl Chunk<'_> {
    /// Poses vertices `start..start + positions.len()`: morph deltas added target by target
    /// (streaming passes the compiler vectorises; per vertex the same sums, in the same order,
    /// as a vertex-by-vertex loop), then the skin vertex by vertex, then normalisation.
    fn pose(&self, start: usize, positions: &mut [Vec3], mut normals: Option<&mut [Vec3]>) {
        let range = start..start + positions.len();
        positions.copy_from_slice(&self.base[range.clone()]);
        if let (Some(out), Some(base)) = (normals.as_deref_mut(), self.base_normals) {
            out.copy_from_slice(&base[range.clone()]);
        }
        let mut bent = false;
        for t in self.active {
            if let Some(d) = t.positions {
                add_scaled(positions, &d[range.clone()], t.weight);
            }
            if let (Some(out), Some(d)) = (normals.as_deref_mut(), t.normals) {
                add_scaled(out, &d[range.clone()], t.weight);
                bent = true;
            }
        }
        if let Some(skin) = self.skin {
            self.skin_range(skin, start, positions, normals.as_deref_mut());
            bent = true;
        }
        if let (true, Some(out)) = (bent, normals) {
            out.iter_mut().for_each(|n| *n = n.normalize_or_zero());
        }
    }

    fn skin_range(
        &self,
        skin: &Skinning<'_>,
        start: usize,
        positions: &mut [Vec3],
        mut normals: Option<&mut [Vec3]>,
    ) {
        for (i, p) in positions.iter_mut().enumerate() {
            let m = blend(skin, start + i);
            *p = m.transform_point3a(Vec3A::from(*p)).into();
            if let Some(n) = normals.as_deref_mut().map(|n| &mut n[i]) {
                *n = transform_normal(&m.matrix3, Vec3A::from(*n)).into();
            }
        }
    }
}

/// `out[i] += w * d[i]`.
#[inline]
fn add_scaled(out: &mut [Vec3], d: &[Vec3], w: f32) {
    for (o, d) in out.iter_mut().zip(d) {
        *o += w * *d;
    }
}

/// `Σ w_i J_i` over vertex `v`'s influences; zero weights are skipped.
#[inline]
fn blend(skin: &Skinning<'_>, v: usize) -> Affine3A {
    let sets = skin.influences.sets();
    let range = v * sets..(v + 1) * sets;
    let joints = &skin.influences.joints()[range.clone()];
    let weights = &skin.influences.weights()[range];
    let mut m = Affine3A::ZERO;
    for (j, w) in joints.iter().zip(weights) {
        for (&joint, &weight) in j.iter().zip(w) {
            if weight != 0.0 {
                let jm = &skin.joint_matrices[usize::from(joint)];
                m.matrix3 += jm.matrix3 * weight;
                m.translation += jm.translation * weight;
            }
        }
    }
    m
}

/// `n` under the linear map `m`: the cofactor matrix of `m` times `n`, pointing the way the
/// inverse transpose would (the sign of `det m`).
#[inline]
fn transform_normal(m: &Mat3A, n: Vec3A) -> Vec3A {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    let bc = b.cross(c);
    let n = bc * n.x + c.cross(a) * n.y + a.cross(b) * n.z;
    if a.dot(bc) < 0.0 { -n } else { n }
}

/// Morphs `base` with `targets` at `weights` into `out` (see [`Deformation::apply`]).
///
/// ```
/// use glam::Vec3;
/// use kinetrace_animation::{MorphTarget, morph_vertices};
/// use kinetrace_engine::{PosedVertices, TriangleMesh};
///
/// let base = TriangleMesh { positions: vec![Vec3::ZERO], ..Default::default() };
/// let up = MorphTarget { positions: Some(vec![Vec3::Y]), ..Default::default() };
/// let mut out = PosedVertices::default();
/// morph_vertices(&base, &[up], &[0.5], &mut out).unwrap();
/// assert_eq!(out.positions, [Vec3::new(0.0, 0.5, 0.0)]);
/// ```
pub fn morph_vertices(
    base: &TriangleMesh,
    targets: &[MorphTarget],
    weights: &[f32],
    out: &mut PosedVertices,
) -> Result<(), AnimationError> {
    Deformation {
        morph: Some(Morph { targets, weights }),
        skin: None,
    }
    .apply(base, out)
}

/// Skins `base` with `influences` and one matrix per joint into `out` (see
/// [`Deformation::apply`]).
///
/// ```
/// use glam::{Affine3A, Vec3};
/// use kinetrace_animation::{JointInfluences, skin_vertices};
/// use kinetrace_engine::{PosedVertices, TriangleMesh};
///
/// let base = TriangleMesh { positions: vec![Vec3::ZERO], ..Default::default() };
/// let influences = JointInfluences::new(vec![(vec![[0, 1, 0, 0]], vec![[0.5, 0.5, 0.0, 0.0]])]).unwrap();
/// let joints = [Affine3A::IDENTITY, Affine3A::from_translation(Vec3::X)];
/// let mut out = PosedVertices::default();
/// skin_vertices(&base, &influences, &joints, &mut out).unwrap();
/// assert_eq!(out.positions, [Vec3::new(0.5, 0.0, 0.0)]);
/// ```
pub fn skin_vertices(
    base: &TriangleMesh,
    influences: &JointInfluences,
    joint_matrices: &[Affine3A],
    out: &mut PosedVertices,
) -> Result<(), AnimationError> {
    Deformation {
        morph: None,
        skin: Some(Skinning {
            influences,
            joint_matrices,
        }),
    }
    .apply(base, out)
}

#[cfg(test)]
mod tests;
