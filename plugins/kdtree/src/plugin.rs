//! The kd-tree's ECS side, kept thin: [`KdTreePlugin`] gives every mesh entity whose
//! [`kinetrace_engine::Structure`] is the kd-tree a [`KdTree`], built once per mesh for
//! static and rigid objects and rebuilt whenever a deforming object's posed vertices change
//! (the engine's [`ObjectStructurePlugin`] does the bookkeeping; the BVH plugin's top level
//! places the trees).

use std::sync::Arc;

use bevy_ecs::resource::Resource;
use kinetrace_engine::{AccelKind, Intersector, ObjectBuilder, ObjectStructurePlugin, Triangle};

use crate::{KdSettings, KdTree};

/// How the plugin builds kd-trees: the [`KdSettings`] every object's tree uses (a resource;
/// change it to change the next builds: [`KdSettings::approximate`] or [`KdSettings::lazy`]
/// for the cheaper rebuilds of Hunt et al. 2006).
#[derive(Resource, Clone, Debug, Default)]
pub struct KdBuilder(pub KdSettings);

impl ObjectBuilder for KdBuilder {
    const KIND: AccelKind = AccelKind::KdTree;

    fn build(&self, triangles: Vec<Triangle>) -> Arc<dyn Intersector> {
        Arc::new(KdTree::build(&triangles, &self.0))
    }
}

/// kd-trees for the objects the structure choice gives the kd-tree (`--accel kdtree`, or
/// auto's trial).
pub type KdTreePlugin = ObjectStructurePlugin<KdBuilder>;
