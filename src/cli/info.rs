//! `kinetrace info`: what a scene holds.

use std::path::Path;

use kinetrace::Error;

/// Prints the scene's meshes, triangles, instances, clips, skins, camera and lights.
pub fn run(scene: &Path) -> Result<(), Error> {
    let loaded = kinetrace::gltf::load(scene)?;
    println!("{}", loaded.summary());
    Ok(())
}
