//! Opening instances into the top level: a top-level leaf may hold a subtree of an
//! instance's BVH instead of the whole of it, so that the top level is built over boxes that
//! fit the geometry more closely and interleave with other instances' (Benthin, Woop, Wald
//! and Áfra 2017, "Improved two-level BVHs using partial re-braiding"; Embree's two-level
//! builder opens its meshes' BVHs the same way before building the top over them).
//!
//! Each instance starts as one reference to its whole BVH; the reference with the largest
//! world-space area is then replaced by its wide node's children, again and again, until
//! the budget of references is spent. Only instances under the identity are opened: a ray
//! enters an opened instance once per subtree it reaches, which for an instance off the
//! identity means moving it into object space each time.

use std::collections::BinaryHeap;
use std::sync::Arc;

use kinetrace_engine::Aabb;

use super::{Instance, ObjectRef, TopRef};
use crate::Bvh;
use crate::wide::{EMPTY_CHILD, LEAF_BIT};

/// Top-level leaves the opening may make.
///
/// PERF: enough for forest's terrain to interleave with the objects on it (its primary rays
/// gained); more leaves tested no fewer boxes and cost top-level build time every frame
/// (measured in a11c841 and cff35a0).
pub(crate) const BUDGET: usize = 256;

/// A subtree is opened only when its children hold about this many triangles each or more
/// (estimated as the instance's count divided by the fan-out on the way down): entering a
/// leaf of the top level costs a walk's start, which a small subtree does not repay.
///
/// PERF: explode (two morphing identity instances of 2.9 K triangles), opened, entered
/// several leaves per ray and traced slower; with this floor it is not opened, while forest's
/// 131 K-triangle terrain opens to subtrees of about 2 K (measured in cff35a0).
pub(crate) const MIN_TRIANGLES: f32 = 1024.0;

/// The top-level leaves over `instances` (of `blases`): one per instance, then opened
/// largest first while the count stays within `budget` and the children hold about
/// `min_triangles` each ([`MIN_TRIANGLES`] in the product). A lone instance is not opened
/// (nothing would interleave with it).
pub(crate) fn open(
    instances: &[Instance],
    blases: &[Arc<Bvh>],
    budget: usize,
    min_triangles: f32,
) -> Vec<TopRef> {
    let mut refs: Vec<TopRef> = instances
        .iter()
        .enumerate()
        .map(|(k, i)| TopRef {
            inst: k as u32,
            root: 0,
            bounds: i.world_bounds,
        })
        .collect();
    if refs.len() < 2 {
        return refs;
    }
    // The BVH of a leaf that can be opened: an inner node of an identity instance's BVH.
    let openable = |r: &TopRef| {
        let i = &instances[r.inst as usize];
        match i.object {
            ObjectRef::Bvh(b) if i.identity && r.root & LEAF_BIT == 0 => Some(&blases[b as usize]),
            _ => None,
        }
    };
    // Non-negative areas order as their bits do.
    let key = |r: &TopRef| r.bounds.half_area().max(0.0).to_bits();
    // With each leaf, the estimated triangles under it.
    let mut heap: BinaryHeap<(u32, u32, u32)> = refs
        .iter()
        .enumerate()
        .filter_map(|(j, r)| {
            let tris = openable(r)?.len();
            Some((key(r), j as u32, tris as u32))
        })
        .collect();
    while let Some((_, j, tris)) = heap.pop() {
        let r = refs[j as usize];
        let inst = &instances[r.inst as usize];
        let node = &openable(&r)
            .expect("only openable leaves are queued")
            .wide()
            .nodes[r.root as usize];
        let kids: Vec<TopRef> = (0..node.child.len())
            .filter(|&lane| node.child[lane] != EMPTY_CHILD)
            .map(|lane| {
                let (min, max) = node.child_box(lane);
                TopRef {
                    inst: r.inst,
                    root: node.child[lane],
                    bounds: Aabb::new(min, max).transformed(&inst.world_from_object),
                }
            })
            .collect();
        if kids.is_empty() || refs.len() - 1 + kids.len() > budget {
            break;
        }
        let each = tris as f32 / kids.len() as f32;
        if each < min_triangles {
            continue;
        }
        for (n, kid) in kids.into_iter().enumerate() {
            let at = if n == 0 {
                refs[j as usize] = kid;
                j as usize
            } else {
                refs.push(kid);
                refs.len() - 1
            };
            if openable(&kid).is_some() {
                heap.push((key(&kid), at as u32, each as u32));
            }
        }
    }
    refs
}
