//! The world-space box around every vertex of the frame, whose diagonal sets the shadow
//! rays' `tnear` (`1e-4 x diagonal`, as the protocol says). Kept per entity and recomputed
//! only for entities whose transform or mesh changed.

use bevy_ecs::prelude::*;
use bevy_transform::components::GlobalTransform;
use kinetrace_engine::{Aabb, PosedVertices, TraceMesh};
use rayon::prelude::*;

/// World-space box around an entity's transformed vertices (exact, not a transformed box).
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct VertexBounds(pub Aabb);

/// The shadow rays' `tnear` for a scene whose vertices span `bounds`: the protocol's.
pub fn shadow_tnear(bounds: &Aabb) -> f32 {
    (1e-4 * f64::from(bounds.diagonal())) as f32
}

/// How many ulps of the largest coordinate a shadow ray's `tnear` covers at least.
const SURFACE_ULPS: f32 = 8.0;

/// The shadow rays' `tnear` toward `source` in a scene whose vertices span `bounds`: the
/// protocol's ([`shadow_tnear`]), or, where that is smaller, [`SURFACE_ULPS`] ulps of the
/// largest coordinate the rays' ends can have (the scene's, the light's, a parallel ray's
/// far end). A hit point is off its surface by about an ulp of its coordinates, and so is
/// where the shadow ray crosses that surface again: far from the origin (a scene a thousand
/// of its diagonals away) the protocol's offset is an ulp or less, and surfaces shadowed
/// themselves; near it (every protocol scene) the protocol's offset is hundreds of ulps and
/// stays.
pub fn shadow_tnear_toward(bounds: &Aabb, source: &crate::ShadowSource) -> f32 {
    let protocol = shadow_tnear(bounds);
    if bounds.is_empty() {
        return protocol;
    }
    let scene = bounds.min.abs().max(bounds.max.abs()).max_element();
    let reach = match *source {
        crate::ShadowSource::Point(light) => scene.max(light.abs().max_element()),
        crate::ShadowSource::Parallel { reach, .. } => scene + reach,
    };
    protocol.max(SURFACE_ULPS * f32::EPSILON * reach)
}

/// The box around the vertices (posed ones when there is a pose, else `mesh`'s) after
/// `world`.
pub(crate) fn world_vertex_bounds(
    mesh: &TraceMesh,
    posed: Option<&PosedVertices>,
    world: &GlobalTransform,
) -> Aabb {
    let m = world.affine();
    let positions = PosedVertices::positions_of(posed, &mesh.0);
    positions
        .par_chunks(4096)
        .map(|c| Aabb::from_points(c.iter().map(|&p| m.transform_point3(p))))
        .reduce(|| Aabb::EMPTY, Aabb::union)
}

pub(crate) fn insert_vertex_bounds(
    mut commands: Commands,
    q: Query<(Entity, &TraceMesh, Option<&PosedVertices>, &GlobalTransform), Without<VertexBounds>>,
) {
    for (e, mesh, posed, world) in &q {
        commands
            .entity(e)
            .insert(VertexBounds(world_vertex_bounds(mesh, posed, world)));
    }
}

/// Entities whose world-space vertices may have moved.
type MovedMeshes = Or<(
    Changed<GlobalTransform>,
    Changed<TraceMesh>,
    Changed<PosedVertices>,
)>;

pub(crate) fn update_vertex_bounds(
    mut q: Query<
        (
            &TraceMesh,
            Option<&PosedVertices>,
            &GlobalTransform,
            &mut VertexBounds,
        ),
        MovedMeshes,
    >,
) {
    for (mesh, posed, world, mut b) in &mut q {
        b.0 = world_vertex_bounds(mesh, posed, world);
    }
}
