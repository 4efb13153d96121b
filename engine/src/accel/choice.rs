//! Which structure each object is traced through: the user's `--accel` choice, the structures
//! the app's plugins provide, and the per-entity decision the structure plugins read.

use std::collections::BTreeSet;

use bevy_ecs::component::Component;
use bevy_ecs::resource::Resource;

/// A kind of object-space acceleration structure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub enum AccelKind {
    /// Binned-SAH BVH, refitted or rebuilt (`kinetrace_bvh`).
    #[default]
    Bvh,
    /// Uniform grid rebuilt whenever its object moves, coherent grid traversal for packets
    /// (`kinetrace_grid`).
    Grid,
    /// SAH kd-tree, rebuilt whenever its object deforms (`kinetrace_kdtree`).
    KdTree,
}

impl AccelKind {
    /// Every kind, in the order bench rows list them.
    pub const ALL: [AccelKind; 3] = [AccelKind::Bvh, AccelKind::Grid, AccelKind::KdTree];

    /// The kind called `name` (`bvh`, `grid`, `kdtree`).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Bvh => "bvh",
            Self::Grid => "grid",
            Self::KdTree => "kdtree",
        }
    }
}

/// How structures are chosen (`--accel bvh|grid|kdtree|auto`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum AccelMode {
    /// One kind for every object of the scene.
    Fixed(AccelKind),
    /// The BVH for static and rigid objects and for coherently deforming ones; for objects
    /// whose motion keeps the BVH rebuilding, the kind that measured fastest (see
    /// [`AccelSettings`]).
    #[default]
    Auto,
}

impl AccelMode {
    /// The mode called `name` (`auto` or a kind's name).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "auto" => Some(Self::Auto),
            _ => AccelKind::from_name(name).map(Self::Fixed),
        }
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Fixed(k) => k.name(),
        }
    }
}

/// The structure choice: the mode, auto's rule, and the kinds the app's plugins provide
/// (each structure plugin registers its kind when it is added).
///
/// Auto's rule measures instead of guessing: once a deforming object's BVH has been rebuilt
/// (its refit having degraded past the threshold) in at least
/// [`AccelSettings::trial_after_rebuilds`] of its last [`AccelSettings::HISTORY`] updates,
/// every such object is traced through each available kind in turn, for one frame to switch
/// and [`AccelSettings::trial_frames`] frames measured; the kind with the lowest median frame
/// time (update + primary + shadow) keeps them, the BVH unless another kind beats it by
/// [`AccelSettings::switch_margin`]. Objects that deform coherently (refits keep up) stay on
/// the BVH without a trial.
#[derive(Resource, Clone, Debug, PartialEq)]
pub struct AccelSettings {
    /// `--accel`.
    pub mode: AccelMode,
    /// Rebuilds among the last [`AccelSettings::HISTORY`] BVH updates that make a deforming
    /// object a candidate for auto's trial; 0 turns the trial off (the BVH everywhere).
    pub trial_after_rebuilds: u32,
    /// Frames measured per kind in the trial (after one frame to switch).
    pub trial_frames: u32,
    /// How much faster than the BVH (a fraction of its median frame time) another kind must
    /// be in the trial to take the candidates over: the BVH is kept within that margin, so
    /// that noise between medians of a few frames does not decide (forest's trial, whose
    /// one deforming object is 578 of 1.4 M triangles, ranked the kinds differently from
    /// one run to the next; measured in 4c4d01b). Default 0.1.
    pub switch_margin: f64,
    /// The kinds some plugin of the app builds.
    pub available: BTreeSet<AccelKind>,
}

impl AccelSettings {
    /// Updates of a deforming object that auto's rule looks back over.
    pub const HISTORY: u32 = 8;

    /// The kind an object gets in a fixed mode, or the BVH when the chosen kind's plugin is
    /// missing (an object must be traced through something).
    pub fn fixed_or_bvh(&self, kind: AccelKind) -> AccelKind {
        if self.available.contains(&kind) {
            kind
        } else {
            AccelKind::Bvh
        }
    }
}

impl Default for AccelSettings {
    fn default() -> Self {
        Self {
            mode: AccelMode::Auto,
            trial_after_rebuilds: 4,
            trial_frames: 3,
            switch_margin: 0.1,
            available: BTreeSet::new(),
        }
    }
}

/// The structure an entity's object is traced through, written by the choice system at the
/// start of `Stage::Update` and read by the structure plugins: each builds (and keeps up to
/// date) structures only for the entities of its kind, and drops what it built for an entity
/// that moved to another kind.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Structure(pub AccelKind);

/// The recent updates of a deforming object's BVH, for auto's rule: bit `i` set when the
/// update `i` frames ago was a rebuild.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct RebuildHistory {
    /// Most recent update in bit 0.
    pub bits: u32,
    /// Updates recorded (saturating).
    pub updates: u32,
}

impl RebuildHistory {
    /// Records one update.
    pub fn push(&mut self, rebuilt: bool) {
        self.bits = (self.bits << 1) | u32::from(rebuilt);
        self.updates = self.updates.saturating_add(1);
    }

    /// Rebuilds among the last `n` updates.
    pub fn rebuilds(&self, n: u32) -> u32 {
        let mask = if n >= 32 { u32::MAX } else { (1 << n) - 1 };
        (self.bits & mask).count_ones()
    }
}
