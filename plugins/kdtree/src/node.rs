//! The 8-byte node, after pbrt-v4's `KdTreeNode` (`mmp/pbrt-v4:src/pbrt/cpu/aggregates.cpp`).
//!
//! # Memory layout
//!
//! `bits`: the low two bits are the split axis (0, 1, 2) or [`LEAF`] (3). An inner node's
//! upper 30 bits are the index of its above child (its below child is the next node, so the
//! tree is stored depth-first); `payload` is the split position's `f32` bits. A leaf's upper
//! 30 bits are its reference count, or [`LAZY_COUNT`] for a subtree not built yet; `payload`
//! is its first reference in the tree's reference list (or the lazy slot's index).

/// Flag value of a leaf in the low two bits.
pub const LEAF: u32 = 3;

/// Count of a leaf that stands for an unbuilt (lazy) subtree.
pub const LAZY_COUNT: u32 = (1 << 30) - 1;

/// One kd-tree node: inner (axis, split, above child) or leaf (count, first reference).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct KdNode {
    bits: u32,
    payload: u32,
}

const _: () = assert!(core::mem::size_of::<KdNode>() == 8);

impl KdNode {
    /// An inner node splitting `axis` at `split`, its above child at `above`.
    pub fn inner(axis: usize, split: f32, above: u32) -> Self {
        debug_assert!(axis < 3 && above < (1 << 30));
        Self {
            bits: axis as u32 | (above << 2),
            payload: split.to_bits(),
        }
    }

    /// A leaf of `count` references from `first`.
    pub fn leaf(first: u32, count: u32) -> Self {
        debug_assert!(count < LAZY_COUNT);
        Self {
            bits: LEAF | (count << 2),
            payload: first,
        }
    }

    /// A leaf standing for lazy slot `slot`.
    pub fn lazy(slot: u32) -> Self {
        Self {
            bits: LEAF | (LAZY_COUNT << 2),
            payload: slot,
        }
    }

    /// Whether this is a leaf (built or lazy).
    #[inline(always)]
    pub fn is_leaf(&self) -> bool {
        self.bits & 3 == LEAF
    }

    /// Whether this leaf stands for an unbuilt subtree.
    #[inline(always)]
    pub fn is_lazy(&self) -> bool {
        self.bits == LEAF | (LAZY_COUNT << 2)
    }

    /// Split axis of an inner node.
    #[inline(always)]
    pub fn axis(&self) -> usize {
        (self.bits & 3) as usize
    }

    /// Split position of an inner node.
    #[inline(always)]
    pub fn split(&self) -> f32 {
        f32::from_bits(self.payload)
    }

    /// Index of an inner node's above child.
    #[inline(always)]
    pub fn above(&self) -> u32 {
        self.bits >> 2
    }

    /// A leaf's references `first..first + count`.
    #[inline(always)]
    pub fn range(&self) -> core::ops::Range<usize> {
        let first = self.payload as usize;
        first..first + (self.bits >> 2) as usize
    }

    /// A lazy leaf's slot.
    #[inline(always)]
    pub fn slot(&self) -> usize {
        self.payload as usize
    }

    /// This node moved by `nodes` node indices, `refs` references and `slots` lazy slots
    /// (a subtree built apart and appended).
    pub(crate) fn relocated(self, nodes: u32, refs: u32, slots: u32) -> Self {
        if self.is_lazy() {
            Self::lazy(self.payload + slots)
        } else if self.is_leaf() {
            Self {
                bits: self.bits,
                payload: self.payload + refs,
            }
        } else {
            Self::inner(self.axis(), self.split(), self.above() + nodes)
        }
    }
}
