//! kinetrace's contract: the geometry every structure speaks (rays, hits, boxes, triangle
//! tests), the scene components and resources, the ordered frame schedule, and the traits an
//! acceleration structure implements. Every plugin crate depends on this one; none depends on
//! another structure's crate. The glTF loader also depends on the animation crate (its clips,
//! skins and morph targets), the Bevy bridge on both.

pub mod accel;
pub mod geometry;
pub mod lanes;
pub mod light;
pub mod material;
pub mod scene;
pub mod schedule;
pub mod simd;
#[cfg(feature = "testing")]
pub mod testing;

pub use accel::{
    AccelKind, AccelMode, AccelSettings, AccelStats, BruteForce, Intersector, ObjectAccel,
    ObjectBuilder, ObjectStructurePlugin, RebuildHistory, SceneAccel, Structure, TopLevelBuilder,
    TraversalStats, ValidationError,
};
pub use geometry::{Aabb, Hit, PACKET_RAYS, Ray, RayPacket, Triangle};
pub use light::{LightKind, PlacedLight, TraceLight};
pub use material::{AlphaMask, AlphaMasked, AlphaMode, TextureRef, TraceMaterial};
pub use scene::*;
pub use schedule::{
    ClockSource, EnginePlugin, EngineSystems, FrameClock, ObjectsOf, OwnPropagation, Stage,
    UpdateSystems,
};

/// The types a host or a plugin usually needs.
pub mod prelude {
    pub use crate::accel::{
        AccelKind, AccelMode, AccelSettings, AccelStats, BruteForce, Intersector, ObjectAccel,
        ObjectBuilder, ObjectStructurePlugin, RebuildHistory, SceneAccel, Structure,
        TraversalStats,
    };
    pub use crate::geometry::{Aabb, Hit, PACKET_RAYS, Ray, RayPacket, Triangle};
    pub use crate::light::{LightKind, PlacedLight, TraceLight};
    pub use crate::material::{AlphaMasked, AlphaMode, TextureRef, TraceMaterial};
    pub use crate::scene::*;
    pub use crate::schedule::{
        ClockSource, EnginePlugin, EngineSystems, FrameClock, ObjectsOf, OwnPropagation, Stage,
        UpdateSystems,
    };
}
