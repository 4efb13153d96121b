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

/// The shadow rays' `tnear` for a scene whose vertices span `bounds`.
pub fn shadow_tnear(bounds: &Aabb) -> f32 {
    (1e-4 * f64::from(bounds.diagonal())) as f32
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
