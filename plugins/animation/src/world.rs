//! World matrices of this frame, in `f64`, evaluated from local `Transform`s up the `ChildOf`
//! chain (glTF 2.0 §3.5.3: `world = parent_world · T · R · S`).
//!
//! Posing runs in `Stage::Animate`, before bevy_transform propagates `GlobalTransform`, so the
//! `GlobalTransform`s of joints still hold the previous frame. Rather than move posing after
//! propagation (which would put vertex work between propagation and the acceleration-structure
//! updates and make `Stage::Animate` not the place where animation ends), the pose system
//! evaluates the few world matrices it needs itself: each entity's chain is walked once a
//! frame and memoised, so skins that share joints (robot's four skins share 43) share the
//! work. `f64`, as the reference harness does, keeps `inverse(entity_world) · joint_world`
//! exact to `f32` rounding even under large scales (robot's hands are scaled by 100).

use bevy_ecs::entity::EntityHashMap;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::{Affine3A, DMat4, Mat3A, Vec3A};

/// Longest `ChildOf` chain followed; a longer one (or a cycle) has no world matrix.
const MAX_DEPTH: usize = 1 << 12;

/// Memoised world matrices of one frame.
#[derive(Debug, Default)]
pub struct WorldMatrices {
    memo: EntityHashMap<DMat4>,
    chain: Vec<Entity>,
}

impl WorldMatrices {
    /// Forgets the previous frame.
    pub fn clear(&mut self) {
        self.memo.clear();
    }

    /// `entity`'s world matrix from the local transforms of it and its ancestors, or `None`
    /// when it has no `Transform` (or its chain is a cycle). An ancestor without a `Transform`
    /// ends the chain, as a root.
    pub fn get(
        &mut self,
        entity: Entity,
        nodes: &Query<(&Transform, Option<&ChildOf>)>,
    ) -> Option<DMat4> {
        if let Some(world) = self.memo.get(&entity) {
            return Some(*world);
        }
        self.chain.clear();
        let mut at = entity;
        let mut world = loop {
            if let Some(world) = self.memo.get(&at) {
                break *world;
            }
            let Ok((_, parent)) = nodes.get(at) else {
                if at == entity {
                    return None;
                }
                break DMat4::IDENTITY;
            };
            if self.chain.len() == MAX_DEPTH {
                return None;
            }
            self.chain.push(at);
            match parent {
                Some(parent) => at = parent.parent(),
                None => break DMat4::IDENTITY,
            }
        };
        for &e in self.chain.iter().rev() {
            let (local, _) = nodes.get(e).ok()?;
            world *= local_matrix(local);
            self.memo.insert(e, world);
        }
        Some(world)
    }
}

/// `T · R · S` in `f64`.
pub fn local_matrix(t: &Transform) -> DMat4 {
    DMat4::from_scale_rotation_translation(
        t.scale.as_dvec3(),
        t.rotation.as_dquat(),
        t.translation.as_dvec3(),
    )
}

/// The top three rows of `m`, rounded to `f32` (the bottom row of a world matrix times an
/// inverse bind matrix is `0 0 0 1` in any valid file, and the reference harness drops it too).
pub fn affine_from(m: &DMat4) -> Affine3A {
    Affine3A {
        matrix3: Mat3A::from_cols(
            m.x_axis.truncate().as_vec3().into(),
            m.y_axis.truncate().as_vec3().into(),
            m.z_axis.truncate().as_vec3().into(),
        ),
        translation: Vec3A::from(m.w_axis.truncate().as_vec3()),
    }
}
