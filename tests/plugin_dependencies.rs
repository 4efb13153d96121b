//! A structure plugin whose objects nothing would trace refuses to start, naming what is
//! missing; with the BVH plugin's top level it starts.

use bevy_app::App;

fn finish(app: &mut App) -> Result<(), String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| app.finish())).map_err(|e| {
        e.downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    })
}

#[test]
fn the_grid_and_the_kd_tree_without_the_top_level_refuse_to_start() {
    fn grid(app: &mut App) {
        app.add_plugins(kinetrace::grid::GridPlugin::default());
    }
    fn kdtree(app: &mut App) {
        app.add_plugins(kinetrace::kdtree::KdTreePlugin::default());
    }
    /// A structure plugin's name and how to add it.
    type Adds = (&'static str, fn(&mut App));
    let plugins: [Adds; 2] = [("grid", grid), ("kdtree", kdtree)];
    for (kind, plugin) in plugins {
        let mut app = App::new();
        app.add_plugins(kinetrace::engine::EnginePlugin);
        plugin(&mut app);
        let message = finish(&mut app).expect_err(kind);
        assert!(
            message.contains(kind) && message.contains("BvhPlugin"),
            "{kind}: {message}"
        );
        let mut app = App::new();
        app.add_plugins((kinetrace::engine::EnginePlugin, kinetrace::bvh::BvhPlugin));
        plugin(&mut app);
        finish(&mut app).unwrap_or_else(|e| panic!("{kind} with the BVH plugin: {e}"));
    }
}
