//! Build and traversal settings, with `const fn` presets in the manner of madmann91/bvh's
//! `default_builder.h` `Config` and obvhs' `BvhBuildParams`.

use bevy_ecs::resource::Resource;

/// Which ray–triangle test the leaves use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum TriangleTest {
    /// Woop, Benthin and Wald 2013: no ray slips through a shared edge or vertex.
    #[default]
    Watertight,
    /// Möller–Trumbore 1997: fewer operations, not watertight.
    MollerTrumbore,
}

/// How a [`crate::Bvh`] is built and traversed. Also the plugin's resource: every BLAS the
/// [`crate::BvhPlugin`] builds uses the settings current at build time.
///
/// The SAH cost of a split is `traversal_cost + intersection_cost * (A_L N_L + A_R N_R) / A`
/// and of a leaf `intersection_cost * N` (Wald 2007); only their ratio matters.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct BvhSettings {
    /// Centroid bins per axis for large nodes (Wald 2007 uses 16–32). Small nodes use fewer:
    /// `min(bins, 4 + n / 4)`, as Embree does, since their sweep would cost more than it saves.
    pub bins: u32,
    /// Most triangles a leaf holds; larger nodes are always split.
    pub max_leaf_size: u32,
    /// SAH cost of visiting one node (box tests of its two children included).
    pub traversal_cost: f32,
    /// SAH cost of one ray–triangle test.
    pub intersection_cost: f32,
    /// Subtrees with at least this many primitives are built in parallel (`rayon::join`).
    pub parallel_threshold: u32,
    /// Nodes with at least this many primitives are binned in parallel chunks.
    pub parallel_binning_threshold: u32,
    /// The leaf test.
    pub triangle_test: TriangleTest,
}

impl BvhSettings {
    /// Quick builds for geometry rebuilt every frame: 8 bins, leaves up to 4.
    pub const fn fast() -> Self {
        Self {
            bins: 8,
            ..Self::medium()
        }
    }

    /// The default: 16 bins, leaves of up to 4 triangles, traversal cost 1 to 1 triangle test
    /// (measured on bunny and dragon: the ratio moved primary-ray speed by under 5 % between
    /// 0.5 and 2), parallel below 4096 primitives per subtree, parallel binning above 64 Ki.
    pub const fn medium() -> Self {
        Self {
            bins: 16,
            max_leaf_size: 4,
            traversal_cost: 1.0,
            intersection_cost: 1.0,
            parallel_threshold: 4096,
            parallel_binning_threshold: 65536,
            triangle_test: TriangleTest::Watertight,
        }
    }

    /// Best trees from binning alone: 32 bins.
    pub const fn high() -> Self {
        Self {
            bins: 32,
            ..Self::medium()
        }
    }

    /// These settings with `test` as the leaf test.
    pub const fn with_triangle_test(mut self, test: TriangleTest) -> Self {
        self.triangle_test = test;
        self
    }
}

impl Default for BvhSettings {
    fn default() -> Self {
        Self::medium()
    }
}
