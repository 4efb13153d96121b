//! The ECS side every object-space structure other than the BVH shares (a uniform grid, a
//! kd-tree): [`ObjectStructurePlugin`] keeps an [`ObjectAccel`] on every mesh entity whose
//! [`Structure`] names its kind, built from the entity's posed vertices (rebuilt whenever they
//! change: these structures are not refitted) or from its mesh (built once, shared by every
//! instance of the mesh), and drops it from entities that moved to another kind. The BVH
//! plugin's top level places these structures like its own BVHs.

use std::collections::HashMap;
use std::marker::PhantomData;
use std::sync::{Arc, Weak};
use std::time::Instant;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use super::{AccelKind, AccelSettings, Intersector, ObjectAccel, Structure};
use crate::geometry::Triangle;
use crate::scene::{
    FrameStats, ObjectUpdate, PosedVertices, TraceMesh, TriangleMesh, UpdateAction,
};
use crate::schedule::{ObjectsOf, UpdateSystems};

/// How a structure plugin builds its structure over one object's triangles.
pub trait ObjectBuilder: Resource + Clone {
    /// The kind it builds.
    const KIND: AccelKind;

    /// The structure over `triangles` (object space; `Hit::prim` must index them), which it
    /// may keep (they are made for it).
    fn build(&self, triangles: Vec<Triangle>) -> Arc<dyn Intersector>;
}

/// Keeps an [`ObjectAccel`] built by `B` on every mesh entity whose [`Structure`] is
/// `B::KIND`, in `UpdateSystems::Objects`, and takes it back from entities that left the kind
/// in `UpdateSystems::Release` (before any kind builds). `B` is also the plugin's settings resource
/// (inserted with its default unless the app already has one).
pub struct ObjectStructurePlugin<B>(PhantomData<B>);

impl<B> Default for ObjectStructurePlugin<B> {
    fn default() -> Self {
        Self(PhantomData)
    }
}

impl<B: ObjectBuilder + Default> Plugin for ObjectStructurePlugin<B> {
    fn build(&self, app: &mut App) {
        app.init_resource::<AccelSettings>()
            .init_resource::<B>()
            .init_resource::<FrameStats>()
            .insert_resource(SharedCache::<B>::default());
        app.world_mut()
            .resource_mut::<AccelSettings>()
            .available
            .insert(B::KIND);
        app.add_systems(
            PostUpdate,
            (
                drop_other_kinds::<B>.in_set(UpdateSystems::Release),
                update_objects::<B>.in_set(ObjectsOf(B::KIND)),
            ),
        );
    }

    fn finish(&self, app: &mut App) {
        assert!(
            app.world().contains_resource::<TopLevelBuilder>(),
            "kinetrace: the {} plugin builds object structures, but no plugin builds the top \
             level that traces them: add kinetrace_bvh::BvhPlugin (KinetracePlugins has it)",
            B::KIND.name()
        );
    }
}

/// Says which plugin builds the top level over every kind's object structures (and publishes
/// [`crate::SceneAccel`]): without one, object structures are built and nothing traces them.
/// The BVH plugin inserts it; [`ObjectStructurePlugin`] refuses to start without it.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopLevelBuilder(pub &'static str);

/// Marks an [`ObjectAccel`] built by the plugin of `B` (so that it drops only its own).
#[derive(Component)]
struct BuiltBy<B: Send + Sync + 'static>(PhantomData<fn() -> B>);

/// Structures built over a mesh's own positions, held weakly by mesh, shared by instances.
#[derive(Resource)]
struct SharedCache<B: Send + Sync + 'static> {
    entries: HashMap<usize, (Weak<TriangleMesh>, Weak<dyn Intersector>)>,
    kind: PhantomData<fn() -> B>,
}

impl<B: Send + Sync + 'static> Default for SharedCache<B> {
    fn default() -> Self {
        Self {
            entries: HashMap::new(),
            kind: PhantomData,
        }
    }
}

impl<B: Send + Sync + 'static> SharedCache<B> {
    fn get(&self, mesh: &TraceMesh) -> Option<Arc<dyn Intersector>> {
        let (m, s) = self.entries.get(&mesh.key())?;
        let same = m.upgrade().is_some_and(|m| Arc::ptr_eq(&m, &mesh.0));
        same.then(|| s.upgrade()).flatten()
    }
}

/// What tells whether an entity still wants this kind's structure.
type BuiltRow<'a> = (Entity, Option<&'a Structure>, Has<TraceMesh>);

/// Removes this kind's structure from entities whose [`Structure`] is now another kind (or
/// that lost their mesh).
fn drop_other_kinds<B: ObjectBuilder>(
    mut commands: Commands,
    built: Query<BuiltRow<'_>, With<BuiltBy<B>>>,
) {
    for (entity, structure, has_mesh) in &built {
        if !has_mesh || structure.is_none_or(|s| s.0 != B::KIND) {
            commands
                .entity(entity)
                .remove::<(ObjectAccel, BuiltBy<B>)>();
        }
    }
}

/// What [`update_objects`] reads of an entity of this kind.
type Row<'a> = (
    Entity,
    &'a TraceMesh,
    Option<&'a PosedVertices>,
    &'a Structure,
    Has<ObjectAccel>,
);

/// Entities of this kind that need a structure: new to it, or whose geometry changed.
type Needs<B> = Or<(
    Without<BuiltBy<B>>,
    Changed<PosedVertices>,
    Changed<TraceMesh>,
)>;

/// Builds the structures of this kind's entities that need one: deforming entities over their
/// posed vertices (in parallel), the others once per distinct mesh. An entity that stopped
/// deforming goes back to its mesh's shared structure in that frame.
fn update_objects<B: ObjectBuilder>(
    mut commands: Commands,
    builder: Res<B>,
    mut cache: ResMut<SharedCache<B>>,
    mut stats: ResMut<FrameStats>,
    query: Query<Row<'_>, Needs<B>>,
    ours: Query<Row<'_>, With<BuiltBy<B>>>,
    mut unposed: RemovedComponents<PosedVertices>,
) {
    let start = Instant::now();
    let mut jobs: Vec<(Entity, &TraceMesh, Option<&PosedVertices>, bool)> = Vec::new();
    for (entity, mesh, posed, structure, had) in &query {
        if structure.0 == B::KIND {
            jobs.push((entity, mesh, posed, had));
        }
    }
    let mut gone: Vec<Entity> = unposed.read().collect();
    gone.sort_unstable();
    gone.dedup();
    for (entity, mesh, posed, structure, had) in gone.into_iter().filter_map(|e| ours.get(e).ok()) {
        if structure.0 == B::KIND && !query.contains(entity) {
            jobs.push((entity, mesh, posed, had));
        }
    }
    if jobs.is_empty() {
        return;
    }
    // Meshes traced as they are: one build per distinct mesh not already cached.
    let mut missing: HashMap<usize, &TraceMesh> = HashMap::new();
    for &(_, mesh, posed, _) in &jobs {
        if !is_posed(mesh, posed) && cache.get(mesh).is_none() {
            missing.entry(mesh.key()).or_insert(mesh);
        }
    }
    let missing: Vec<&TraceMesh> = missing.into_values().collect();
    let shared = par_build(&*builder, &missing, |m| m.0.triangles());
    for (mesh, (accel, _)) in missing.iter().zip(&shared) {
        let entry = (Arc::downgrade(&mesh.0), Arc::downgrade(accel));
        cache.entries.insert(mesh.key(), entry);
    }
    stats.object_builds += shared.len() as u64;
    // Deforming entities: their own structure over this frame's pose.
    let posed: Vec<&(Entity, &TraceMesh, Option<&PosedVertices>, bool)> =
        jobs.iter().filter(|j| is_posed(j.1, j.2)).collect();
    let own = par_build(&*builder, &posed, |j| {
        j.2.map_or_else(Vec::new, |p| p.triangles(&j.1.0))
    });
    stats.object_builds += own.len() as u64;
    for (&&(entity, mesh, _, had), (accel, ms)) in posed.iter().zip(own) {
        stats.objects.push(ObjectUpdate {
            entity,
            name: mesh.0.name.clone(),
            action: if had {
                UpdateAction::Rebuild
            } else {
                UpdateAction::Build
            },
            degradation: 0.0,
            ms,
            structure: B::KIND,
        });
        insert::<B>(&mut commands, entity, accel);
    }
    for &(entity, mesh, posed, _) in &jobs {
        if !is_posed(mesh, posed)
            && let Some(accel) = cache.get(mesh)
        {
            insert::<B>(&mut commands, entity, accel);
        }
    }
    // Keep the shared structures alive until the commands above hand them to their entities.
    drop(shared);
    cache
        .entries
        .retain(|_, (m, s)| m.strong_count() > 0 && s.strong_count() > 0);
    stats.accel_ms += start.elapsed().as_secs_f64() * 1e3;
}

/// True when `posed` holds this frame's pose of `mesh` (a deforming entity), false for an
/// entity traced with its mesh's own positions.
fn is_posed(mesh: &TraceMesh, posed: Option<&PosedVertices>) -> bool {
    PosedVertices::of(posed, &mesh.0).is_some()
}

/// Builds one structure per item, in parallel, with each build's milliseconds.
fn par_build<B: ObjectBuilder, T: Sync>(
    builder: &B,
    items: &[T],
    triangles: impl Fn(&T) -> Vec<Triangle> + Sync,
) -> Vec<(Arc<dyn Intersector>, f64)> {
    use rayon::prelude::*;
    items
        .par_iter()
        .map(|item| {
            let t = Instant::now();
            let s = builder.build(triangles(item));
            (s, t.elapsed().as_secs_f64() * 1e3)
        })
        .collect()
}

fn insert<B: ObjectBuilder>(commands: &mut Commands, entity: Entity, accel: Arc<dyn Intersector>) {
    commands.entity(entity).insert((
        ObjectAccel {
            accel,
            kind: B::KIND.name(),
        },
        BuiltBy::<B>(PhantomData),
    ));
}
