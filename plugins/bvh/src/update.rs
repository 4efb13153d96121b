//! The per-object update of a deforming object's BVH, as Lauterbach et al. 2006
//! ("RT-DEFORM: Interactive ray tracing of dynamic scenes using BVHs") choose it: refit
//! bottom-up every frame, measure the refitted tree's degradation ([`Bvh::degradation`]), and
//! rebuild it from scratch once the degradation passes a threshold. Wald, Boulos and
//! Shirley 2007 ("Ray tracing deformable scenes using dynamic bounding volume hierarchies")
//! refit the same way and rebuild on a measured loss of performance instead; the two fixed
//! modes ([`UpdateMode::Refit`], [`UpdateMode::Rebuild`]) are the ends of that trade-off,
//! kept for measuring it.

use bevy_ecs::resource::Resource;
use glam::Vec3;
use kinetrace_engine::UpdateAction;

use crate::{Bvh, BvhSettings};

/// The default [`UpdateSettings::restructure_tolerance`]: on marbles.glb (32 spheres in one
/// mesh) it keeps one subtree per marble and the restructured tree's SAH cost stays within
/// 0.95–1.04 of a fresh build's; not tuned beyond that (docs/bench-log.md, seventh session).
pub const DEFAULT_RESTRUCTURE_TOLERANCE: f32 = 0.05;

/// The default [`UpdateSettings::bake_max_triangles`]: robot.glb's sixteen rigid parts (33 to
/// 570 triangles, each its own mesh, carried by the skeleton's joints) trace faster baked
/// than through the top level; a mesh this small costs little to move and refit (measured
/// in 47bc862).
pub const DEFAULT_BAKE_MAX_TRIANGLES: usize = 4096;

/// What to do with a deforming object's BVH when its vertices moved.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum UpdateMode {
    /// Refit, and rebuild when the degradation passes
    /// [`UpdateSettings::rebuild_threshold`] (Lauterbach et al. 2006).
    #[default]
    Auto,
    /// Always refit, never rebuild (the tree keeps its build-time topology forever).
    Refit,
    /// Rebuild every frame the vertices moved (what incoherent motion wants).
    Rebuild,
}

/// How deforming objects are updated: the plugin's resource, read every frame.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct UpdateSettings {
    /// The strategy.
    pub mode: UpdateMode,
    /// Under [`UpdateMode::Auto`], rebuild when [`Bvh::degradation`] after a refit is above
    /// this: the area-weighted mean relative change of the nodes' build-time surface-area
    /// ratios.
    pub rebuild_threshold: f32,
    /// Under [`UpdateMode::Auto`], a rebuild keeps the subtrees every node of which has a
    /// ratio within this relative change of its build's, and rebuilds only above them
    /// ([`Bvh::restructure`]); 0 rebuilds from scratch.
    pub restructure_tolerance: f32,
    /// Meshes of at most this many triangles that no other entity shares, placed off the
    /// identity (and every such deforming mesh), get a BVH over their world-space triangles, kept up to
    /// date as deforming ones are (refit, rebuilt past the threshold) when the entity
    /// moves, placed in the top level under the identity: rays skip the move into object
    /// space, which for small parts costs more than moving their vertices. 0 keeps every
    /// BVH in object space.
    pub bake_max_triangles: usize,
}

impl UpdateSettings {
    /// The default: [`UpdateMode::Auto`] with a threshold of 0.03.
    ///
    /// PERF: of the thresholds tried in `kinetrace tradeoff` on the protocol's deforming
    /// scenes, 0.03 keeps up with the better of refit-only and rebuild-every-frame on each;
    /// 0.05 fell behind rebuilding on explode once packets made tracing the larger share of
    /// a frame (measured in c845554). Lauterbach et al.'s 0.3–0.4 never rebuilds explode
    /// (this formula saturates near 0.23 with 4-triangle leaves, see `quality.rs`).
    pub const fn auto() -> Self {
        Self {
            mode: UpdateMode::Auto,
            rebuild_threshold: 0.03,
            restructure_tolerance: DEFAULT_RESTRUCTURE_TOLERANCE,
            bake_max_triangles: DEFAULT_BAKE_MAX_TRIANGLES,
        }
    }

    /// Refit only.
    pub const fn refit() -> Self {
        Self {
            mode: UpdateMode::Refit,
            ..Self::auto()
        }
    }

    /// Rebuild every changed frame.
    pub const fn rebuild() -> Self {
        Self {
            mode: UpdateMode::Rebuild,
            ..Self::auto()
        }
    }

    /// These settings with `tolerance` as the restructure tolerance (0: full rebuilds).
    pub const fn with_restructure_tolerance(mut self, tolerance: f32) -> Self {
        self.restructure_tolerance = tolerance;
        self
    }

    /// These settings with `n` as [`UpdateSettings::bake_max_triangles`] (0: no baking).
    pub const fn with_bake_max_triangles(mut self, n: usize) -> Self {
        self.bake_max_triangles = n;
        self
    }

    /// These settings with `threshold` as the rebuild threshold.
    pub const fn with_threshold(mut self, threshold: f32) -> Self {
        self.rebuild_threshold = threshold;
        self
    }
}

impl Default for UpdateSettings {
    fn default() -> Self {
        Self::auto()
    }
}

/// What [`Bvh::update_indexed`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpdateOutcome {
    /// Refit or rebuild.
    pub action: UpdateAction,
    /// The degradation the decision was taken on: the refitted tree's (so above the
    /// threshold for a rebuild under [`UpdateMode::Auto`]), 0 when no refit was made.
    pub degradation: f32,
}

impl Bvh {
    /// Brings the tree to the triangles `indices` make of `positions` (the same topology it
    /// was built for) as `update` says: refit, refit and rebuild past the threshold, or
    /// rebuild with `build`.
    ///
    /// A rebuild under [`UpdateMode::Auto`] happens in the frame whose refit measured the
    /// degradation, so no frame is traced through a tree past the threshold (the refit it
    /// throws away costs a few percent of the build).
    ///
    /// ```
    /// use glam::Vec3;
    /// use kinetrace_bvh::{Bvh, BvhSettings, UpdateSettings};
    /// use kinetrace_engine::UpdateAction;
    ///
    /// let mut v = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(3.0, 0.0, 0.0), Vec3::new(4.0, 0.0, 0.0), Vec3::new(3.0, 1.0, 0.0)];
    /// let f = [[0, 1, 2], [3, 4, 5]];
    /// let mut bvh = Bvh::build_indexed(&v, &f, &BvhSettings::default());
    /// v.iter_mut().for_each(|p| p.z += 0.01);
    /// let done = bvh.update_indexed(&v, &f, &UpdateSettings::auto(), &BvhSettings::default());
    /// assert_eq!(done.action, UpdateAction::Refit);
    /// ```
    ///
    /// # Panics
    ///
    /// When `indices.len()` differs from [`Bvh::len`], or an index is out of range.
    pub fn update_indexed(
        &mut self,
        positions: &[Vec3],
        indices: &[[u32; 3]],
        update: &UpdateSettings,
        build: &BvhSettings,
    ) -> UpdateOutcome {
        if update.mode == UpdateMode::Rebuild {
            *self = Bvh::build_indexed(positions, indices, build);
            return UpdateOutcome {
                action: UpdateAction::Rebuild,
                degradation: 0.0,
            };
        }
        assert_eq!(
            indices.len(),
            self.len(),
            "an update needs the same triangles"
        );
        let degradation = self.refit_binary_by(|i| indices[i].map(|k| positions[k as usize]));
        let rebuild = update.mode == UpdateMode::Auto && degradation > update.rebuild_threshold;
        let kept = (rebuild && update.restructure_tolerance > 0.0)
            .then(|| self.restructure(update.restructure_tolerance, build))
            .flatten();
        let action = match kept {
            _ if !rebuild => UpdateAction::Refit,
            Some(r) if r.cut > 1 => UpdateAction::Restructure,
            // The whole tree still fits its build.
            Some(_) => UpdateAction::Refit,
            None => {
                *self = Bvh::build_indexed(positions, indices, build);
                UpdateAction::Rebuild
            }
        };
        if action == UpdateAction::Refit {
            self.refit_wide();
        }
        UpdateOutcome {
            action,
            degradation,
        }
    }
}
