//! The grid's ECS side, kept thin: [`GridPlugin`] gives every mesh entity whose
//! [`kinetrace_engine::Structure`] is the grid a [`Grid`] of its own, rebuilt whenever its
//! posed vertices change (the engine's [`ObjectStructurePlugin`] does the bookkeeping; the
//! BVH plugin's top level places the grids).

use std::sync::Arc;

use bevy_ecs::resource::Resource;
use kinetrace_engine::{AccelKind, Intersector, ObjectBuilder, ObjectStructurePlugin, Triangle};

use crate::{Grid, GridSettings};

/// How the plugin builds grids: the [`GridSettings`] every object's grid uses (a resource;
/// change it to change the next builds).
#[derive(Resource, Clone, Debug, Default, PartialEq)]
pub struct GridBuilder(pub GridSettings);

impl ObjectBuilder for GridBuilder {
    const KIND: AccelKind = AccelKind::Grid;

    fn build(&self, triangles: Vec<Triangle>) -> Arc<dyn Intersector> {
        Arc::new(Grid::build_from_vec(triangles, &self.0))
    }
}

/// Grids for the objects the structure choice gives the grid (`--accel grid`, or auto's rule).
pub type GridPlugin = ObjectStructurePlugin<GridBuilder>;
