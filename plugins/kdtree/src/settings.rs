//! Build settings, with `const fn` presets in the manner of madmann91/bvh's
//! `default_builder.h` `Config`.

/// How split planes are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum KdMode {
    /// The exact SAH over every event (triangle box boundary) of a node, found by the
    /// O(N log N) sweep of Wald and Havran 2006.
    Exact,
    /// The SAH evaluated at `samples` evenly spaced planes per axis (plus the planes that cut
    /// off empty space at either end), the counts between samples interpolated linearly and
    /// the piecewise-quadratic cost minimised in closed form (Hunt, Mark and Stoll 2006).
    /// Nodes with at most [`KdSettings::exact_below`] references use the exact sweep.
    Approximate {
        /// Sampled planes per axis (at least 1; Hunt et al. use 8 to 32).
        samples: u32,
    },
}

/// How a [`crate::KdTree`] is built.
///
/// The SAH cost of a split is `traversal_cost + intersection_cost * (A_L N_L + A_R N_R) / A`,
/// multiplied by `1 - empty_bonus` when one side holds no triangle; a leaf costs
/// `intersection_cost * N`. A node becomes a leaf when no split is cheaper, or at
/// [`KdSettings::max_depth`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KdSettings {
    /// Exact or approximate SAH.
    pub mode: KdMode,
    /// Build subtrees below [`KdSettings::lazy_below`] references only when a ray first
    /// reaches them (Hunt et al. 2006's lazy build).
    pub lazy: bool,
    /// With `lazy`: nodes with at most this many references become unbuilt subtrees.
    pub lazy_below: usize,
    /// SAH cost of one inner node visit.
    pub traversal_cost: f32,
    /// SAH cost of one ray–triangle test.
    pub intersection_cost: f32,
    /// Fraction of the cost saved by a split that cuts off empty space (Wald and Havran use
    /// 0.2, i.e. their `lambda = 0.8`).
    pub empty_bonus: f32,
    /// Deepest level (root 0); `None`: `8 + 1.3 log2 N`, as Wald and Havran. Capped at
    /// [`crate::MAX_DEPTH`].
    pub max_depth: Option<u32>,
    /// Clip a straddling triangle's box to each child ("perfect splits"); without it the
    /// child gets the triangle's box cut by the plane only.
    pub clip: bool,
    /// With [`KdMode::Approximate`]: nodes with at most this many references use the exact
    /// sweep (sorting their events is then cheaper than the error it avoids).
    pub exact_below: usize,
    /// Subtrees with at least this many references are built in parallel (`rayon::join`).
    pub parallel_threshold: usize,
}

impl KdSettings {
    /// The default: exact SAH, perfect splits, traversal 1, intersection 1.5, empty bonus
    /// 0.2, depth `8 + 1.3 log2 N`, subtrees of 2048 references or more in parallel.
    pub const fn exact() -> Self {
        Self {
            mode: KdMode::Exact,
            lazy: false,
            lazy_below: 512,
            traversal_cost: 1.0,
            intersection_cost: 1.5,
            empty_bonus: 0.2,
            max_depth: None,
            clip: true,
            exact_below: 48,
            parallel_threshold: 2048,
        }
    }

    /// Approximate SAH with 16 samples per axis, exact below 48 references.
    pub const fn approximate() -> Self {
        Self {
            mode: KdMode::Approximate { samples: 16 },
            ..Self::exact()
        }
    }

    /// The approximate build, lazy: subtrees of at most 512 references built on first use.
    pub const fn lazy() -> Self {
        Self {
            lazy: true,
            ..Self::approximate()
        }
    }

    /// These settings with `lazy` set.
    pub const fn with_lazy(mut self, lazy: bool) -> Self {
        self.lazy = lazy;
        self
    }

    /// The depth limit for `n` triangles.
    pub fn depth_limit(&self, n: usize) -> u32 {
        let d = self
            .max_depth
            .unwrap_or_else(|| (8.0 + 1.3 * (n.max(1) as f32).log2()).round() as u32);
        d.min(crate::MAX_DEPTH)
    }
}

impl Default for KdSettings {
    fn default() -> Self {
        Self::exact()
    }
}
