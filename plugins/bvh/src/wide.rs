//! The traversal format: the binary BVH collapsed into a [`WIDTH`]-wide BVH whose nodes hold
//! their children's boxes in SoA form (Embree `kernels/bvh/bvh_node_aabb.h`; tinybvh
//! `BVH4_CPU::ConvertFrom`; Wald, Benthin and Boulos 2008, "Getting rid of packets"; Dammertz
//! et al. 2008, "Shallow bounding volume hierarchies for fast SIMD ray tracing of incoherent
//! rays"), and every binary leaf turned into one [`Tri4`] block. The binary tree stays the
//! format that is built (and later refitted); this one is derived from it in one linear pass.
//!
//! Collapsing follows the usual greedy rule: a node adopts the children of its largest-area
//! inner child until it has [`WIDTH`] children or only leaves.
//!
//! PERF: eight children a node (Embree's BVH8 on AVX2 and AVX-512 machines): one slab test
//! over eight boxes is one 256-bit operation per plane, and the tree is about two thirds as
//! deep as the 4-wide one it replaced. Packets gained; single rays, which test twice the
//! boxes for fewer nodes, lost some (see [`WIDTH`]; measured in fc9efc8 and bbe7e8d).

use kinetrace_engine::Triangle;
use rayon::prelude::*;

use crate::node::BvhNode;
use crate::tri4::Tri4;

/// Set in a child reference that names a leaf block.
pub const LEAF_BIT: u32 = 1 << 31;

/// A child slot that holds nothing (its box is empty, so no ray enters it).
pub const EMPTY_CHILD: u32 = u32::MAX;

/// Children per node of the traversal format. Every walk (single rays, packets, the top
/// level) is written for this width; 4 builds the previous 4-wide format.
pub const WIDTH: usize = 8;

/// Bits of a leaf reference that hold the block index (the two above hold `count - 1`).
const BLOCK_MASK: u32 = (1 << 29) - 1;

/// A node of the wide traversal BVH: 256 bytes (four cache lines) at [`WIDTH`] 8.
///
/// # Memory layout
///
/// ```text
/// byte   0..192  bounds: [[f32; 8]; 6]  min x, max x, min y, max y, min z, max z; lane = child
/// byte 192..224  child: [u32; 8]        node index, LEAF_BIT | (count - 1) << 29 | block, or EMPTY_CHILD
/// byte 224..256  padding
/// ```
///
/// Nodes are stored depth-first, children after parents; node 0 is the root.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct WideNode {
    /// Children's box planes by axis, `[min_x, max_x, min_y, max_y, min_z, max_z]`.
    pub bounds: [[f32; WIDTH]; 6],
    /// Children's references.
    pub child: [u32; WIDTH],
}

const _: () = assert!(core::mem::size_of::<WideNode>() == 32 * WIDTH);

impl WideNode {
    const EMPTY: Self = Self {
        bounds: [
            [f32::INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
            [f32::INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
            [f32::INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
        ],
        child: [EMPTY_CHILD; WIDTH],
    };

    /// Child `i`'s box as `(min, max)`.
    pub fn child_box(&self, i: usize) -> (glam::Vec3, glam::Vec3) {
        let b = &self.bounds;
        (
            glam::Vec3::new(b[0][i], b[2][i], b[4][i]),
            glam::Vec3::new(b[1][i], b[3][i], b[5][i]),
        )
    }
}

/// The lanes of a node set in `m` as bits (child `i` is bit `i`).
#[inline(always)]
pub(crate) fn child_bits(m: &[bool; WIDTH]) -> u32 {
    const { assert!(WIDTH <= crate::packet::LANES) };
    let mut wide = [false; crate::packet::LANES];
    wide[..WIDTH].copy_from_slice(m);
    u32::from(kinetrace_engine::lanes::bits(&wide))
}

/// Decodes a leaf reference into `(block, count)`.
#[inline(always)]
pub fn leaf_ref(r: u32) -> (usize, u32) {
    ((r & BLOCK_MASK) as usize, ((r >> 29) & 3) + 1)
}

/// A wide BVH over [`Tri4`] blocks, converted from a binary [`crate::Bvh`].
#[derive(Clone, Debug, Default)]
pub struct WideBvh {
    /// Nodes, root first.
    pub nodes: Vec<WideNode>,
    /// Leaf blocks in leaf order.
    pub blocks: Vec<Tri4>,
}

impl WideBvh {
    /// Collapses the binary tree `nodes` over the leaf-order `tris` (input indices
    /// `prim_ids`). An empty tree gives an empty `WideBvh`.
    pub fn from_binary(nodes: &[BvhNode], tris: &[Triangle], prim_ids: &[u32]) -> Self {
        Self::convert(nodes, tris, prim_ids, None)
    }

    /// [`WideBvh::from_binary`], also returning for each wide node the binary node behind
    /// each child slot ([`EMPTY_CHILD`] for an empty slot): what [`WideBvh::refit_boxes`] reads.
    pub(crate) fn from_binary_with_sources(
        nodes: &[BvhNode],
        tris: &[Triangle],
        prim_ids: &[u32],
    ) -> (Self, Vec<[u32; WIDTH]>) {
        let mut src = Vec::with_capacity(nodes.len() / 3 + 1);
        let wide = Self::convert(nodes, tris, prim_ids, Some(&mut src));
        (wide, src)
    }

    fn convert(
        nodes: &[BvhNode],
        tris: &[Triangle],
        prim_ids: &[u32],
        src: Option<&mut Vec<[u32; WIDTH]>>,
    ) -> Self {
        assert!(
            tris.len() < BLOCK_MASK as usize,
            "too many triangles for wide leaf references"
        );
        let mut blocks = Vec::with_capacity(nodes.len() / 2 + 1);
        let nodes = collapse_recording(nodes, src, |leaf| {
            let r = leaf.prim_range();
            debug_assert!(r.len() <= 4, "binary leaves hold at most four triangles");
            let block = blocks.len() as u32;
            blocks.push(Tri4::new(&tris[r.clone()], &prim_ids[r.clone()]));
            LEAF_BIT | ((r.len() as u32 - 1) << 29) | block
        });
        Self { nodes, blocks }
    }

    /// Triangles in the subtree of child reference `r` (0: the whole tree).
    pub fn triangles_under(&self, r: u32) -> usize {
        if self.nodes.is_empty() {
            return 0;
        }
        if r & LEAF_BIT != 0 {
            return leaf_ref(r).1 as usize;
        }
        self.nodes[r as usize]
            .child
            .iter()
            .filter(|&&c| c != EMPTY_CHILD)
            .map(|&c| self.triangles_under(c))
            .sum()
    }

    /// Copies the refitted boxes of the binary `nodes` into the child slots they fill
    /// (`src` from [`WideBvh::from_binary_with_sources`]), in parallel when `parallel`.
    pub(crate) fn refit_boxes(&mut self, nodes: &[BvhNode], src: &[[u32; WIDTH]], parallel: bool) {
        let copy = |(node, lanes): (&mut WideNode, &[u32; WIDTH])| {
            for (slot, &k) in lanes.iter().enumerate() {
                if k != EMPTY_CHILD {
                    set_slot_box(node, slot, &nodes[k as usize]);
                }
            }
        };
        if parallel {
            self.nodes
                .par_iter_mut()
                .zip(src.par_iter())
                .with_min_len(1024)
                .for_each(copy);
        } else {
            self.nodes.iter_mut().zip(src).for_each(copy);
        }
    }

    /// Refills every leaf block from the leaf-order triangles `tris`: block `b` holds the
    /// triangles from slot `block_first[b]` on (as many as it has lanes in use), in parallel
    /// when `parallel`. PERF: reading the leaf-order copy the refit has just refilled, rather
    /// than gathering each lane's triangle by input index again (measured in 946645f).
    pub(crate) fn refit_blocks(&mut self, tris: &[Triangle], block_first: &[u32], parallel: bool) {
        let refill = |(b, &first): (&mut Tri4, &u32)| {
            let count = b.ids.iter().take_while(|&&id| id != u32::MAX).count();
            let first = first as usize;
            *b = Tri4::new(&tris[first..first + count], &b.ids[..count]);
        };
        if parallel {
            self.blocks
                .par_iter_mut()
                .zip(block_first.par_iter())
                .with_min_len(1024)
                .for_each(refill);
        } else {
            self.blocks.iter_mut().zip(block_first).for_each(refill);
        }
    }

    /// For each leaf block, the first leaf-order slot of its triangles, from the binary
    /// `nodes` and the slot sources `src` ([`WideBvh::from_binary_with_sources`]).
    pub(crate) fn block_firsts(&self, nodes: &[BvhNode], src: &[[u32; WIDTH]]) -> Vec<u32> {
        let mut first = vec![0u32; self.blocks.len()];
        for (node, lanes) in self.nodes.iter().zip(src) {
            for (&r, &k) in node.child.iter().zip(lanes) {
                if r != EMPTY_CHILD && r & LEAF_BIT != 0 {
                    first[leaf_ref(r).0] = nodes[k as usize].left_first;
                }
            }
        }
        first
    }
}

/// Writes binary node `b`'s box into child slot `slot` of `node`.
#[inline]
fn set_slot_box(node: &mut WideNode, slot: usize, b: &BvhNode) {
    for axis in 0..3 {
        node.bounds[2 * axis][slot] = b.min[axis];
        node.bounds[2 * axis + 1][slot] = b.max[axis];
    }
}

/// Collapses a binary tree into wide nodes (root first, children after parents);
/// `leaf(node)` gives the reference stored for each binary leaf.
pub(crate) fn collapse(bin: &[BvhNode], leaf: impl FnMut(&BvhNode) -> u32) -> Vec<WideNode> {
    collapse_recording(bin, None, leaf)
}

/// [`collapse`], pushing each wide node's binary sources into `src` when given.
fn collapse_recording(
    bin: &[BvhNode],
    src: Option<&mut Vec<[u32; WIDTH]>>,
    leaf: impl FnMut(&BvhNode) -> u32,
) -> Vec<WideNode> {
    let mut conv = Converter {
        bin,
        out: Vec::with_capacity(bin.len() / 3 + 1),
        src,
        leaf,
    };
    if bin.is_empty() {
        return conv.out;
    }
    if bin[0].is_leaf() {
        let mut root = WideNode::EMPTY;
        conv.push_node();
        conv.place(&mut root, 0, 0, 0);
        conv.out[0] = root;
    } else {
        conv.convert(0);
    }
    conv.out
}

struct Converter<'a, 'b, F> {
    bin: &'a [BvhNode],
    out: Vec<WideNode>,
    src: Option<&'b mut Vec<[u32; WIDTH]>>,
    leaf: F,
}

impl<F: FnMut(&BvhNode) -> u32> Converter<'_, '_, F> {
    /// Appends an empty node (and its empty sources); returns its index.
    fn push_node(&mut self) -> usize {
        self.out.push(WideNode::EMPTY);
        if let Some(src) = self.src.as_deref_mut() {
            src.push([EMPTY_CHILD; WIDTH]);
        }
        self.out.len() - 1
    }

    /// Converts the binary inner node `b` and its subtree; returns its wide index.
    fn convert(&mut self, b: usize) -> u32 {
        let mut kids = [0usize; WIDTH];
        let mut n = 0;
        let root = &self.bin[b];
        for c in [root.left_first as usize, root.left_first as usize + 1] {
            kids[n] = c;
            n += 1;
        }
        while n < WIDTH {
            // The largest inner child gives up its place to its two children.
            let widest = (0..n)
                .filter(|&i| !self.bin[kids[i]].is_leaf())
                .max_by(|&i, &j| {
                    let (a, b) = (
                        self.bin[kids[i]].aabb().half_area(),
                        self.bin[kids[j]].aabb().half_area(),
                    );
                    a.total_cmp(&b)
                });
            let Some(i) = widest else { break };
            let l = self.bin[kids[i]].left_first as usize;
            kids[i] = l;
            kids[n] = l + 1;
            n += 1;
        }
        let index = self.push_node();
        let mut node = WideNode::EMPTY;
        for (slot, &k) in kids[..n].iter().enumerate() {
            self.place(&mut node, index, slot, k);
        }
        self.out[index] = node;
        index as u32
    }

    /// Puts binary node `k` (leaf or inner) into child slot `slot` of `node`, the wide
    /// node at `index`.
    fn place(&mut self, node: &mut WideNode, index: usize, slot: usize, k: usize) {
        let b = self.bin[k];
        set_slot_box(node, slot, &b);
        if let Some(src) = self.src.as_deref_mut() {
            src[index][slot] = k as u32;
        }
        node.child[slot] = if b.is_leaf() {
            (self.leaf)(&b)
        } else {
            self.convert(k)
        };
    }
}
