//! What the shading reads of each drawn entity, borrowed from the world for one frame, and
//! the lookup from a hit's entity to it.

use bevy_ecs::entity::{Entity, EntityHashMap};
use glam::{Affine3A, Mat3, Vec2, Vec3, Vec3A, Vec4};
use kinetrace_engine::{Hit, PosedVertices, TextureRef, TraceMaterial, TriangleMesh};

use super::lanes::{LANES, Lane};

/// A texture with the mesh's coordinate set it reads.
#[derive(Clone, Copy, Debug)]
struct Textured<'a> {
    texture: &'a TextureRef,
    uvs: &'a [Vec2],
}

impl<'a> Textured<'a> {
    /// `texture` over its coordinate set as `mesh` is drawn (posed by a morph when `posed`
    /// moved it), or `None` when the mesh lacks the set.
    fn of(
        texture: Option<&'a TextureRef>,
        mesh: &'a TriangleMesh,
        posed: Option<&'a PosedVertices>,
    ) -> Option<Self> {
        let texture = texture?;
        let uvs = PosedVertices::tex_coords_of(posed, mesh, texture.tex_coord as usize)?;
        (uvs.len() == mesh.positions.len()).then_some(Self { texture, uvs })
    }

    /// The texture at barycentrics `(w, u, v)` of corners `idx`.
    #[inline(always)]
    fn sample(&self, idx: [u32; 3], bary: [f32; 3]) -> Vec4 {
        self.texture
            .sampler
            .sample(&self.texture.texture, self.at(idx, bary))
    }

    /// [`Self::at`] at every lane's barycentrics `(1 - u[l] - v[l], u[l], v[l])` of corners
    /// `idx`, by component (the same operations in the same order, lane by lane).
    #[inline(always)]
    fn at_lanes(&self, idx: [u32; 3], u: &Lane, v: &Lane) -> [Lane; 2] {
        let [a, b, c] = idx.map(|i| self.uvs[i as usize]);
        let m = self.texture.transform;
        let (x, y) = (m.matrix2.x_axis, m.matrix2.y_axis);
        let mut out = [[0.0; LANES]; 2];
        for l in 0..LANES {
            let w = 1.0 - u[l] - v[l];
            let p = [
                a.x * w + b.x * u[l] + c.x * v[l],
                a.y * w + b.y * u[l] + c.y * v[l],
            ];
            // `Affine2::transform_point2`: `matrix2 * p + translation`.
            out[0][l] = (x.x * p[0] + y.x * p[1]) + m.translation.x;
            out[1][l] = (x.y * p[0] + y.y * p[1]) + m.translation.y;
        }
        out
    }

    /// Where [`Self::sample`] reads the image: the texture coordinate at barycentrics
    /// `(w, u, v)` of corners `idx`, transformed.
    #[inline(always)]
    fn at(&self, idx: [u32; 3], [w, u, v]: [f32; 3]) -> Vec2 {
        let [a, b, c] = idx.map(|i| self.uvs[i as usize]);
        self.texture
            .transform
            .transform_point2(a * w + b * u + c * v)
    }
}

/// A hit's triangle as its corners' vertex indices and its barycentrics `(w, u, v)`.
type SurfacePoint = ([u32; 3], [f32; 3]);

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
    /// Linear RGBA base colour factor.
    pub base_color: Vec4,
    /// Linear vertex colours, one per vertex.
    colors: Option<&'a [Vec4]>,
    /// The base colour texture.
    base_texture: Option<Textured<'a>>,
    /// Linear RGB emission factor.
    emissive: Vec3,
    /// The emissive texture.
    emissive_texture: Option<Textured<'a>>,
    /// [`Self::flat_albedo`], worked out once.
    flat_albedo: Option<Vec3>,
    /// [`Self::flat_emission`], worked out once.
    flat_emission: Option<Vec3>,
}

impl<'a> ShadeObject<'a> {
    /// The shading record of an entity with `mesh`, deformed to `posed` when it has a pose,
    /// drawn with `material` (white without one).
    pub fn new(
        mesh: &'a TriangleMesh,
        posed: Option<&'a PosedVertices>,
        world_from_object: Affine3A,
        material: Option<&'a TraceMaterial>,
    ) -> Self {
        let normal_matrix = Mat3::from(world_from_object.matrix3).inverse().transpose();
        let (positions, normals) = match PosedVertices::of(posed, mesh) {
            Some(p) => (&p.positions[..], p.normals.as_deref()),
            None => (&mesh.positions[..], mesh.normals.as_deref()),
        };
        let colors = mesh
            .colors
            .as_deref()
            .filter(|c| c.len() == mesh.positions.len());
        let mut object = Self {
            indices: &mesh.indices,
            positions,
            normals,
            world_from_object,
            normal_matrix,
            base_color: material.map_or(Vec4::ONE, |m| m.base_color),
            colors,
            base_texture: material
                .and_then(|m| Textured::of(m.base_color_texture.as_ref(), mesh, posed)),
            emissive: material.map_or(Vec3::ZERO, |m| m.emissive),
            emissive_texture: material
                .and_then(|m| Textured::of(m.emissive_texture.as_ref(), mesh, posed)),
            flat_albedo: None,
            flat_emission: None,
        };
        object.flat_albedo = (object.colors.is_none() && object.base_texture.is_none())
            .then(|| object.base_color.truncate());
        object.flat_emission = match object.emissive_texture {
            _ if !object.emits() => Some(Vec3::ZERO),
            None => Some(object.emissive),
            Some(_) => None,
        };
        object
    }

    /// Triangle `prim`'s corners and corner normals in world space (the geometric normal at
    /// every corner when the mesh has none), for [`Corners::surface`].
    #[inline(always)]
    pub(crate) fn corners(&self, prim: u32) -> Corners {
        let idx = self.indices[prim as usize];
        let [a, b, c] = idx.map(|i| self.positions[i as usize]);
        let normals = match self.normals {
            Some(ns) => idx.map(|i| self.normal_matrix * ns[i as usize]),
            None => [self.normal_matrix * (b - a).cross(c - a); 3],
        };
        Corners {
            points: [a, b, c].map(|p| self.world_from_object.transform_point3(p).into()),
            normals: normals.map(Vec3A::from),
        }
    }

    /// Linear RGBA albedo at a hit: the factor times the vertex colour times the texture.
    ///
    /// PERF: inlined into the shading's per-instruction-set copies: out of line it is the
    /// baseline build, where every `floor` of the texture lookup is a call to libm's
    /// `floorf` (measured in this commit's parent).
    #[inline(always)]
    pub fn albedo(&self, hit: &Hit) -> Vec4 {
        let (c, at) = self.factor_at(hit);
        match (&self.base_texture, at) {
            (Some(t), Some((idx, bary))) => c * t.sample(idx, bary),
            _ => c,
        }
    }

    /// The factor times the vertex colour at a hit, and the hit's corners and barycentrics
    /// when anything varies over the surface (vertex colours or a texture).
    #[inline(always)]
    fn factor_at(&self, hit: &Hit) -> (Vec4, Option<SurfacePoint>) {
        let mut c = self.base_color;
        if self.colors.is_none() && self.base_texture.is_none() {
            return (c, None);
        }
        let idx = self.indices[hit.prim as usize];
        let bary = [1.0 - hit.u - hit.v, hit.u, hit.v];
        if let Some(colors) = self.colors {
            let [a, b, d] = idx.map(|i| colors[i as usize]);
            c *= a * bary[0] + b * bary[1] + d * bary[2];
        }
        (c, Some((idx, bary)))
    }

    /// [`Self::albedo`]'s red, green and blue in two parts: the factor times the vertex
    /// colour, and the base colour texture with the (transformed) coordinate it is read at,
    /// whose colour there multiplies the first (so that a chunk's texture lookups can run
    /// lane-wise, [`super::lanes::Textures`]).
    #[inline(always)]
    pub(crate) fn albedo_parts(&self, hit: &Hit) -> (Vec3, Option<(&'a TextureRef, Vec2)>) {
        let (c, at) = self.factor_at(hit);
        let texture = match (self.base_texture, at) {
            (Some(t), Some((idx, bary))) => Some((t.texture, t.at(idx, bary))),
            _ => None,
        };
        (c.truncate(), texture)
    }

    /// When the albedo on triangle `prim` is the base colour factor times its texture alone
    /// (no vertex colours): the texture, and where each lane at barycentrics `(u[l], v[l])`
    /// reads it, as [`Self::albedo_parts`] finds it for one hit.
    #[inline(always)]
    pub(crate) fn texture_lanes(
        &self,
        prim: u32,
        u: &Lane,
        v: &Lane,
    ) -> Option<(&'a TextureRef, [Lane; 2])> {
        match (self.colors, self.base_texture) {
            (None, Some(t)) => Some((t.texture, t.at_lanes(self.indices[prim as usize], u, v))),
            _ => None,
        }
    }

    /// Linear RGB emission at a hit (inlined as [`Self::albedo`] is).
    #[inline(always)]
    pub fn emission(&self, hit: &Hit) -> Vec3 {
        match &self.emissive_texture {
            None => self.emissive,
            Some(t) if self.emissive != Vec3::ZERO => {
                let idx = self.indices[hit.prim as usize];
                self.emissive
                    * t.sample(idx, [1.0 - hit.u - hit.v, hit.u, hit.v])
                        .truncate()
            }
            Some(_) => Vec3::ZERO,
        }
    }

    /// The albedo when it is the same at every hit (no vertex colours, no texture).
    #[inline(always)]
    pub(crate) fn flat_albedo(&self) -> Option<Vec3> {
        self.flat_albedo
    }

    /// The emission when it is the same at every hit (no emissive texture, or none emitted).
    #[inline(always)]
    pub(crate) fn flat_emission(&self) -> Option<Vec3> {
        self.flat_emission
    }

    /// True when the object emits light.
    #[inline]
    pub fn emits(&self) -> bool {
        self.emissive != Vec3::ZERO
    }
}

/// A triangle's corners in world space and their normals (not unit), so that the pixels
/// that hit it one after another interpolate without fetching or transforming its vertices
/// again.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Corners {
    pub points: [Vec3A; 3],
    pub normals: [Vec3A; 3],
}

impl Corners {
    /// World position and shading normal (not unit) at barycentrics `(u, v)`.
    #[inline(always)]
    pub(crate) fn surface(&self, u: f32, v: f32) -> (Vec3A, Vec3A) {
        let w = 1.0 - u - v;
        let [a, b, c] = self.points;
        let [i, j, k] = self.normals;
        (a * w + b * u + c * v, i * w + j * u + k * v)
    }
}

/// Every drawn entity's [`ShadeObject`], found by entity.
#[derive(Debug, Default)]
pub struct ShadeObjects<'a> {
    objects: Vec<ShadeObject<'a>>,
    index: EntityHashMap<u32>,
}

impl<'a> ShadeObjects<'a> {
    /// The records of `objects`.
    pub fn new(objects: impl IntoIterator<Item = (Entity, ShadeObject<'a>)>) -> Self {
        let mut out = Self::default();
        for (e, o) in objects {
            out.index.insert(e, out.objects.len() as u32);
            out.objects.push(o);
        }
        out
    }

    /// The record of `entity`.
    #[inline]
    pub fn get(&self, entity: Entity) -> Option<&ShadeObject<'a>> {
        self.index.get(&entity).map(|&k| &self.objects[k as usize])
    }
}

/// A lookup that remembers the last entity and triangle asked for: neighbouring pixels
/// mostly hit the same object, often the same triangle, so most pixels skip the hash and
/// many the vertex fetches.
pub(crate) struct Lookup<'o, 'a> {
    objects: &'o ShadeObjects<'a>,
    last: Option<(Entity, Option<&'o ShadeObject<'a>>)>,
    triangle: Option<(Entity, u32, Corners)>,
}

impl<'o, 'a> Lookup<'o, 'a> {
    pub(crate) fn new(objects: &'o ShadeObjects<'a>) -> Self {
        Self {
            objects,
            last: None,
            triangle: None,
        }
    }

    #[inline(always)]
    pub(crate) fn get(&mut self, entity: Entity) -> Option<&'o ShadeObject<'a>> {
        match self.last {
            Some((e, o)) if e == entity => o,
            _ => {
                let o = self.objects.get(entity);
                self.last = Some((entity, o));
                o
            }
        }
    }

    /// The world position and normal (not unit) of `hit` on `obj` (its entity's object).
    #[inline(always)]
    pub(crate) fn surface(&mut self, obj: &ShadeObject<'_>, hit: &Hit) -> (Vec3A, Vec3A) {
        self.corners(obj, hit.entity, hit.prim)
            .surface(hit.u, hit.v)
    }

    /// The world corners of triangle `prim` of `obj` (`entity`'s object).
    #[inline(always)]
    pub(crate) fn corners(&mut self, obj: &ShadeObject<'_>, entity: Entity, prim: u32) -> Corners {
        match &self.triangle {
            Some((e, p, corners)) if *e == entity && *p == prim => *corners,
            _ => {
                let corners = obj.corners(prim);
                self.triangle = Some((entity, prim, corners));
                corners
            }
        }
    }
}
