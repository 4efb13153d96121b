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

impl TriangleTest {
    /// The name the CLI takes and the bench rows print.
    pub fn name(self) -> &'static str {
        match self {
            Self::Watertight => "watertight",
            Self::MollerTrumbore => "moller-trumbore",
        }
    }

    /// The test called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Watertight, Self::MollerTrumbore]
            .into_iter()
            .find(|t| t.name() == name)
    }
}

/// How a [`crate::Bvh`] is built and traversed. Also the plugin's resource: every BLAS the
/// [`crate::BvhPlugin`] builds uses the settings current at build time.
///
/// The SAH cost of a split is `traversal_cost + intersection_cost * (A_L B_L + A_R B_R) / A`
/// and of a leaf `intersection_cost * B` (Wald 2007), where `B = ceil(N / 4)` counts blocks of
/// four triangles, because leaves are tested four at a time ([`crate::Tri4`], Embree's
/// `logBlockSize = 2`); only the ratio of the two costs matters.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct BvhSettings {
    /// Centroid bins per axis for large nodes (Wald 2007 uses 16–32). Small nodes use fewer:
    /// `min(bins, 4 + n / 4)` (Embree uses a similar rule), since their sweep would cost more
    /// than it saves.
    pub bins: u32,
    /// Most triangles a leaf holds, at most 4 (one [`crate::Tri4`] block); larger nodes are
    /// always split.
    pub max_leaf_size: u32,
    /// SAH cost of visiting one node (the box tests of its children included).
    pub traversal_cost: f32,
    /// SAH cost of testing one leaf block (up to four triangles at once).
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

    /// The default: 16 bins, leaves of up to 4 triangles, a binary node visit costing half a
    /// leaf block, subtrees of 4096 primitives or more built in parallel, parallel binning
    /// from 64 Ki primitives.
    ///
    /// The binary tree is traced as a wide collapse of it, where one node test takes the
    /// place of about two binary ones, hence `C_t = C_i / 2` (tuned for the 4-wide collapse
    /// of the time; the 8-wide one keeps it). The ratio only decides which
    /// nodes of at most four triangles stay leaves (larger nodes are always split, and where
    /// does not depend on it): dense meshes keep nearly the same trees, while the sparse
    /// fragments of explode.glb get leaves of one or two triangles, fewer triangle tests per
    /// ray and faster frames (measured in a658dcc and b7ab15d).
    ///
    /// PERF: 16 bins: 32 trace no faster, 8 slower (dragon; measured in 0d3fb83).
    pub const fn medium() -> Self {
        Self {
            bins: 16,
            max_leaf_size: 4,
            traversal_cost: 0.5,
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
