//! Scene components and resources. Transforms are bevy_transform's (`Transform`,
//! `GlobalTransform`, `ChildOf`); everything else a ray tracer needs to know about an entity
//! or a frame lives here.

use std::sync::Arc;

use bevy_ecs::prelude::*;
use glam::{Vec2, Vec3, Vec4};

use crate::light::PlacedLight;

use crate::accel::TraversalStats;
use crate::geometry::{Aabb, Hit, Triangle};

/// Triangle geometry in object space, shared by every instance that draws it.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct TriangleMesh {
    /// Name, for messages and `info`.
    pub name: String,
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Per-vertex normals, when the source had them.
    pub normals: Option<Vec<Vec3>>,
    /// Triangles as vertex indices, each `< positions.len()`.
    pub indices: Vec<[u32; 3]>,
    /// Texture coordinate sets (`TEXCOORD_0`, `TEXCOORD_1`, ...), each one per vertex;
    /// `(0, 0)` is the image's top-left corner.
    pub tex_coords: Vec<Vec<Vec2>>,
    /// Linear RGBA vertex colours (`COLOR_0`), one per vertex, when the source had them.
    pub colors: Option<Vec<Vec4>>,
}

impl TriangleMesh {
    /// Triangle `i`'s corners.
    #[inline]
    pub fn triangle(&self, i: usize) -> Triangle {
        self.indices[i].map(|k| self.positions[k as usize])
    }

    /// All triangles' corners.
    pub fn triangles(&self) -> Vec<Triangle> {
        (0..self.indices.len()).map(|i| self.triangle(i)).collect()
    }

    /// The box around all vertices.
    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(self.positions.iter().copied())
    }

    /// The unit geometric normal of triangle `i` (zero for a degenerate triangle).
    pub fn face_normal(&self, i: usize) -> Vec3 {
        let [a, b, c] = self.triangle(i);
        (b - a).cross(c - a).normalize_or_zero()
    }
}

/// An entity's triangle geometry. Entities that share one `Arc` are instances of one mesh
/// and share one object-space acceleration structure.
#[derive(Component, Debug, Clone)]
pub struct TraceMesh(pub Arc<TriangleMesh>);

impl TraceMesh {
    /// A mesh component owning `mesh`.
    pub fn new(mesh: TriangleMesh) -> Self {
        Self(Arc::new(mesh))
    }

    /// An identifier equal for all instances of the same geometry.
    pub fn key(&self) -> usize {
        Arc::as_ptr(&self.0) as usize
    }
}

/// An entity's deformed geometry this frame (skinned and/or morphed), in the entity's own
/// object space (the space its `GlobalTransform` maps to world), with the topology of its
/// [`TraceMesh`]. Present only on deforming entities; where present it replaces the mesh's
/// positions (and normals, and the texture coordinate sets a morph moves) for tracing and
/// shading. Written in `Stage::Animate`, only when the pose changed, so
/// `Changed<PosedVertices>` says what to refit.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct PosedVertices {
    /// Posed vertex positions, one per mesh vertex.
    pub positions: Vec<Vec3>,
    /// Posed normals, when the mesh has normals.
    pub normals: Option<Vec<Vec3>>,
    /// Posed texture coordinates by set (`TEXCOORD_n` at index `n`), for the sets a morph
    /// target moves; `None` (or past the end) for a set left as the mesh's.
    pub tex_coords: Vec<Option<Vec<Vec2>>>,
}

impl PosedVertices {
    /// `posed` when it is a pose of `mesh` (one position per vertex, normals when it has any
    /// of the same count); `None` without a pose, or for a pose left from another mesh (a new
    /// mesh not posed yet), which every stage then ignores for the mesh's own positions.
    #[inline]
    pub fn of<'a>(posed: Option<&'a Self>, mesh: &TriangleMesh) -> Option<&'a Self> {
        let n = mesh.positions.len();
        posed.filter(|p| p.positions.len() == n && p.normals.as_ref().is_none_or(|v| v.len() == n))
    }

    /// Texture coordinate set `set` as `mesh` is drawn with: the pose's when it moved the
    /// set (and has one per vertex), else the mesh's own; `None` when the mesh lacks the set.
    #[inline]
    pub fn tex_coords_of<'a>(
        posed: Option<&'a Self>,
        mesh: &'a TriangleMesh,
        set: usize,
    ) -> Option<&'a [Vec2]> {
        let own = mesh.tex_coords.get(set)?;
        let posed = Self::of(posed, mesh)
            .and_then(|p| p.tex_coords.get(set)?.as_deref())
            .filter(|uvs| uvs.len() == own.len());
        Some(posed.unwrap_or(own))
    }

    /// The positions `mesh` is traced with: [`Self::of`]'s pose, else its own.
    #[inline]
    pub fn positions_of<'a>(posed: Option<&'a Self>, mesh: &'a TriangleMesh) -> &'a [Vec3] {
        Self::of(posed, mesh).map_or(&mesh.positions, |p| &p.positions)
    }

    /// Triangle `i` of `mesh` at these positions.
    #[inline]
    pub fn triangle(&self, mesh: &TriangleMesh, i: usize) -> Triangle {
        mesh.indices[i].map(|k| self.positions[k as usize])
    }

    /// All triangles of `mesh` at these positions.
    pub fn triangles(&self, mesh: &TriangleMesh) -> Vec<Triangle> {
        (0..mesh.indices.len())
            .map(|i| self.triangle(mesh, i))
            .collect()
    }
}

/// What the update stage did to one object's acceleration structure this frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UpdateAction {
    /// Built for the first time (or after its mesh changed).
    Build,
    /// Refitted bottom-up.
    Refit,
    /// Rebuilt from scratch because its quality degraded past the threshold (or the update
    /// mode says rebuild).
    Rebuild,
    /// Rebuilt above the subtrees that still fit their build, which were refitted and kept
    /// (selective restructuring), because its quality degraded past the threshold.
    Restructure,
}

impl UpdateAction {
    /// The name the bench rows print.
    pub fn name(self) -> &'static str {
        match self {
            Self::Build => "build",
            Self::Refit => "refit",
            Self::Rebuild => "rebuild",
            Self::Restructure => "restructure",
        }
    }

    /// True for a build, a rebuild or a restructure: the topology was (partly) made anew.
    pub fn rebuilt(self) -> bool {
        self != Self::Refit
    }
}

/// One object's update record in [`FrameStats::objects`].
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectUpdate {
    /// The entity.
    pub entity: Entity,
    /// Its mesh's name.
    pub name: String,
    /// What was done.
    pub action: UpdateAction,
    /// Normalised sum of SAH-ratio changes since the last build (0 right after a build).
    pub degradation: f32,
    /// Milliseconds spent on it.
    pub ms: f64,
    /// The kind of structure updated.
    pub structure: crate::accel::AccelKind,
}

/// A perspective camera looking down its entity's local -Z with +Y up.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct TraceCamera {
    /// Vertical field of view in radians.
    pub yfov: f32,
    /// What the lights' irradiance is multiplied by for display: at 1, a white surface facing
    /// a light of irradiance 1 is full white. kinetrace's glTF loader sets it from the file's
    /// lights at rest (1 / their irradiance at the scene's centre), Bevy's bridge from the
    /// camera's `Exposure`.
    pub exposure: f32,
}

impl Default for TraceCamera {
    fn default() -> Self {
        Self {
            yfov: 0.8,
            exposure: 1.0,
        }
    }
}

/// Marks a light that kinetrace added because the scene had none: it follows the camera.
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct Headlight;

/// Frame size and tracing options.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Screen tile edge in pixels: the unit of parallel work.
    pub tile: u32,
    /// Trace shadow rays toward the point light.
    pub shadows: bool,
    /// Packets or single rays.
    pub trace: TraceMode,
    /// Packet edge in pixels (4, 8 or 16: 16, 64 or 256 rays per packet).
    pub packet: u32,
    /// Samples per pixel, a square (1, 4, 9, 16, ...): the image is traced at
    /// [`RenderSettings::spp_edge`] times its width and height, each pixel's samples at the
    /// centres of a regular grid of strata within it, and the shading averages them. At 1 the
    /// one sample is the pixel's centre.
    pub spp: u32,
}

impl RenderSettings {
    /// Samples along each side of a pixel: the square root of [`RenderSettings::spp`]
    /// (rounded, at least 1).
    pub fn spp_edge(&self) -> u32 {
        ((self.spp.max(1) as f64).sqrt().round() as u32).max(1)
    }

    /// The traced image's size: the pixels' times [`RenderSettings::spp_edge`].
    pub fn sample_size(&self) -> (u32, u32) {
        let k = self.spp_edge();
        (self.width * k, self.height * k)
    }
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            width: 1024,
            height: 1024,
            tile: 16,
            shadows: true,
            trace: TraceMode::Auto,
            packet: 8,
            spp: 1,
        }
    }
}

/// How the trace stage hands rays to the acceleration structure. The hits are the same
/// either way; only the time differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TraceMode {
    /// Packets for coherent rays (a tile's primary rays; a tile's shadow rays when enough of
    /// its pixels hit), single rays otherwise.
    #[default]
    Auto,
    /// Every ray alone.
    Single,
    /// Every tile's rays as packets, however few of its pixels hit (a structure may still
    /// trace fewer than four rays one by one).
    Packet,
}

impl TraceMode {
    /// The mode called `name` (`auto`, `single`, `packet`).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "auto" => Some(Self::Auto),
            "single" => Some(Self::Single),
            "packet" => Some(Self::Packet),
            _ => None,
        }
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Single => "single",
            Self::Packet => "packet",
        }
    }
}

/// What the trace stage found for each pixel, row 0 at the top.
#[derive(Resource, Debug, Default, Clone)]
pub struct TraceResult {
    /// Width in samples (pixels times `spp_edge`).
    pub width: u32,
    /// Height in samples (pixels times `spp_edge`).
    pub height: u32,
    /// Samples along each side of a pixel ([`RenderSettings::spp_edge`]; 0 is taken as 1).
    pub spp_edge: u32,
    /// Primary hit per sample (per pixel at one sample per pixel), row-major.
    pub primary: Vec<Option<Hit>>,
    /// Shadow-ray answer per pixel toward the first light, `lights[0]` (the protocol's point
    /// light in its one-light scenes); false where the primary ray missed, and everywhere
    /// without a light.
    pub occluded: Vec<bool>,
    /// The lights of this frame, placed, in entity order.
    pub lights: Vec<PlacedLight>,
    /// Shadow-ray answers per pixel toward `lights[1..]`, one list per light.
    pub occluded_more: Vec<Vec<bool>>,
    /// Camera position of the primary rays.
    pub eye: Vec3,
    /// The camera's [`TraceCamera::exposure`].
    pub exposure: f32,
}

impl TraceResult {
    /// The shadow answers toward light `i` of [`Self::lights`] (empty past the last).
    pub fn occluded_by(&self, i: usize) -> &[bool] {
        match i {
            0 => &self.occluded,
            i => self.occluded_more.get(i - 1).map_or(&[], Vec::as_slice),
        }
    }
}

/// The shaded image, RGBA8, row 0 at the top.
#[derive(Resource, Debug, Default, Clone)]
pub struct Framebuffer {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Pixels, `width * height` of them, 8-bit sRGB with alpha 255.
    pub pixels: Vec<[u8; 4]>,
    /// The same pixels as linear RGB before clamping and encoding (exposure applied), for
    /// HDR outputs: filled only while the shading is asked to keep them
    /// (`kinetrace_shade::ShadingParams::hdr`), else empty.
    pub hdr: Vec<[f32; 3]>,
}

/// What a frame cost and did: the literature's counters and the milliseconds per stage.
#[derive(Resource, Debug, Default, Clone)]
pub struct FrameStats {
    /// The frame these stats are for.
    pub frame: u64,
    /// Animation sampling and posing.
    pub animate_ms: f64,
    /// From the start of the frame to the end of `Stage::Update` (animate, propagation,
    /// acceleration-structure updates): the protocol's `update`.
    pub update_ms: f64,
    /// Acceleration-structure work alone (builds, refits, top level).
    pub accel_ms: f64,
    /// Primary rays.
    pub primary_ms: f64,
    /// Shadow rays.
    pub shadow_ms: f64,
    /// Shading into the framebuffer.
    pub shade_ms: f64,
    /// The raycast column's flat shading of the same hits, when it is timed beside the full
    /// shading (`kinetrace_shade::TimeRaycastColumn`); 0 otherwise.
    pub raycast_shade_ms: f64,
    /// Handing the frame on (image files).
    pub output_ms: f64,
    /// Primary rays that hit.
    pub hits: u64,
    /// Sum of primary hit distances in pixel order.
    pub sum_t: f64,
    /// Shadow rays that hit something.
    pub occluded: u64,
    /// Counters of the primary pass.
    pub primary: TraversalStats,
    /// Counters of the shadow pass.
    pub shadow: TraversalStats,
    /// Object-space structures (of every kind) built this frame.
    pub object_builds: u64,
    /// Object-space structures refitted this frame (BVHs: the others are rebuilt).
    pub object_refits: u64,
    /// Top-level rebuilds this frame.
    pub tlas_builds: u64,
    /// Instances in the top level.
    pub instances: u64,
    /// Entities posed (skinned or morphed) this frame.
    pub posed: u64,
    /// Per deforming object: what its structure's update did.
    pub objects: Vec<ObjectUpdate>,
}

/// Warnings collected while loading or running a scene (a default camera, a headlight, ...),
/// for a host to print.
#[derive(Resource, Debug, Default, Clone)]
pub struct Diagnostics {
    /// Human-readable warnings.
    pub warnings: Vec<String>,
}
