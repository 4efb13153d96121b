//! The binary BVH node: Wald's 32-byte layout (Wald 2007, "On fast construction of SAH-based
//! bounding volume hierarchies"; jbikker/tinybvh `BVHNode`), two siblings to a 64-byte line.

use glam::{Vec3, Vec3A};
use kinetrace_engine::Aabb;

/// Binary BVH node, 32 bytes: two siblings share a 64-byte cache line.
///
/// Inner: children at `left_first` and `left_first + 1`. Leaf: `prim_count > 0` primitives
/// from `left_first` in the reordered primitive array.
///
/// # Memory layout
///
/// ```text
/// byte  0..12  min: Vec3      smallest corner
/// byte 12..16  left_first     inner: index of the left child; leaf: first primitive
/// byte 16..28  max: Vec3      largest corner
/// byte 28..32  prim_count     0 for an inner node, else the leaf's primitive count
/// ```
///
/// A [`crate::Bvh`] stores nodes depth-first with every node's children after it: node 0 is
/// the root, node 1 is padding (an empty box, never referenced) so that every sibling pair
/// starts at an even index and fills one 64-byte line ([`NodePair`]), the root's children are
/// at 2 and 3, then come the left child's pair and subtree, then the right child's. A
/// bottom-up refit is therefore one reverse sweep over the array (skipping node 1).
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(32))]
pub struct BvhNode {
    /// Smallest corner of the box.
    pub min: Vec3,
    /// Inner: left child index; leaf: first primitive index.
    pub left_first: u32,
    /// Largest corner of the box.
    pub max: Vec3,
    /// Primitives in a leaf, 0 for an inner node.
    pub prim_count: u32,
}

const _: () = assert!(core::mem::size_of::<BvhNode>() == 32);
const _: () = assert!(core::mem::align_of::<BvhNode>() == 32);

impl BvhNode {
    /// True for a leaf.
    #[inline]
    pub const fn is_leaf(&self) -> bool {
        self.prim_count > 0
    }

    /// The node's box.
    #[inline]
    pub fn aabb(&self) -> Aabb {
        Aabb::new(self.min, self.max)
    }

    /// Smallest corner as an aligned vector.
    #[inline]
    pub fn min_a(&self) -> Vec3A {
        Vec3A::from(self.min)
    }

    /// Largest corner as an aligned vector.
    #[inline]
    pub fn max_a(&self) -> Vec3A {
        Vec3A::from(self.max)
    }

    /// The range of primitives of a leaf.
    #[inline]
    pub fn prim_range(&self) -> core::ops::Range<usize> {
        let first = self.left_first as usize;
        first..first + self.prim_count as usize
    }

    /// An inner node over `aabb` whose children start at `left`.
    pub(crate) fn inner(aabb: Aabb, left: u32) -> Self {
        Self {
            min: aabb.min,
            left_first: left,
            max: aabb.max,
            prim_count: 0,
        }
    }

    /// A leaf over `aabb` holding `count` primitives from `first`.
    pub(crate) fn leaf(aabb: Aabb, first: u32, count: u32) -> Self {
        Self {
            min: aabb.min,
            left_first: first,
            max: aabb.max,
            prim_count: count,
        }
    }
}

/// Two sibling nodes, aligned so that they share one 64-byte cache line: the unit in which a
/// [`crate::Bvh`] allocates its nodes.
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(64))]
pub struct NodePair(pub [BvhNode; 2]);

const _: () = assert!(core::mem::size_of::<NodePair>() == 64);

/// The padding node at index 1: an empty box, so no ray ever enters it.
pub(crate) const PAD_NODE: BvhNode = BvhNode {
    min: Vec3::INFINITY,
    left_first: 0,
    max: Vec3::NEG_INFINITY,
    prim_count: 0,
};
