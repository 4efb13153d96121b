//! Structure checks, the SAH cost of a built tree and its build statistics.
//!
//! [`KdTree::validate`] checks the layout (children after parents, every node reached once,
//! leaf ranges in bounds, split planes inside their cells, so that the children of every
//! node partition its cell) and coverage: every triangle that meets the interior of a leaf's
//! cell (clipped in f64 against the cell shrunk by a hair) is listed in that leaf, and every
//! sample point of every triangle lies in at least one leaf that lists it (so a ray that
//! hits the triangle there finds it, even for triangles lying in a split plane).

use glam::{DVec3, Vec3};
use kinetrace_engine::{Aabb, Triangle};

use crate::node::KdNode;
use crate::{KdTree, Tree};

/// What [`KdTree::build_stats`] reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KdBuildStats {
    /// Inner nodes (built).
    pub inner_nodes: usize,
    /// Leaves (built), lazy subtrees not built yet counted as one leaf each.
    pub leaves: usize,
    /// Leaves with no reference.
    pub empty_leaves: usize,
    /// Triangle references in leaves (an unbuilt subtree's references included).
    pub references: usize,
    /// `references / non-empty leaves`.
    pub refs_per_leaf: f32,
    /// Deepest leaf (root 0).
    pub depth: u32,
    /// Lazy subtrees not built yet.
    pub unbuilt: usize,
    /// Bytes held by nodes, references, leaf-ordered triangles, the soup and the pending
    /// references of unbuilt subtrees.
    pub bytes: usize,
    /// SAH cost (`traversal * SA(inner) + intersection * n * SA(leaf)`, over the root's
    /// area); an unbuilt subtree counts as a leaf of its references.
    pub sah_cost: f32,
}

/// A broken invariant [`KdTree::validate`] found (its `problem`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(crate) enum KdValidationError {
    /// A child index points before its parent or past the nodes.
    #[error("tree {tree} node {node}: child {child} out of order or range")]
    BadChild {
        /// 0 main, `k + 1` lazy subtree `k`.
        tree: usize,
        /// The parent.
        node: usize,
        /// The child index.
        child: usize,
    },
    /// Not every node was reached exactly once.
    #[error("tree {tree}: {reached} of {nodes} nodes reached")]
    Unreached {
        /// 0 main, `k + 1` lazy subtree `k`.
        tree: usize,
        /// Nodes reached.
        reached: usize,
        /// Nodes stored.
        nodes: usize,
    },
    /// A split plane outside its node's cell.
    #[error("tree {tree} node {node}: split {split} on axis {axis} outside the cell")]
    SplitOutside {
        /// 0 main, `k + 1` lazy subtree `k`.
        tree: usize,
        /// The node.
        node: usize,
        /// Its axis.
        axis: usize,
        /// Its plane.
        split: f32,
    },
    /// A leaf's references out of range.
    #[error("tree {tree} node {node}: leaf range out of bounds")]
    BadRange {
        /// 0 main, `k + 1` lazy subtree `k`.
        tree: usize,
        /// The leaf.
        node: usize,
    },
    /// A triangle meets a leaf's cell but is not listed there.
    #[error("triangle {prim} meets the interior of leaf cell {cell:?} but is not listed")]
    Missing {
        /// The triangle.
        prim: u32,
        /// The leaf's cell.
        cell: Aabb,
    },
    /// A point of a triangle lies in no leaf that lists it.
    #[error("triangle {prim}: point {point} lies in no leaf listing it")]
    Uncovered {
        /// The triangle.
        prim: u32,
        /// The point.
        point: Vec3,
    },
}

/// Leaves (with depth and whether unbuilt), the inner-node count and the inner cells (with
/// whether they are in a lazy subtree).
type Cells<'a> = (Vec<(LeafCell<'a>, u32, bool)>, usize, Vec<(Aabb, bool)>);

/// One leaf reached: its cell, its references (none for an unbuilt subtree) and their count
/// (the unbuilt subtree's references).
struct LeafCell<'a> {
    cell: Aabb,
    ids: &'a [u32],
    count: usize,
}

impl KdTree {
    /// Every leaf's cell and references (unbuilt lazy subtrees as one leaf of their
    /// references), with its depth and whether it is an unbuilt slot; the inner nodes'
    /// count and cells.
    fn leaves(&self) -> Result<Cells<'_>, KdValidationError> {
        let mut leaves = Vec::new();
        let mut inner = Vec::new();
        if self.main.nodes.is_empty() {
            return Ok((leaves, 0, inner));
        }
        self.collect(&self.main, 0, self.cell, 0, &mut leaves, &mut inner)?;
        let n = inner.len();
        Ok((leaves, n, inner))
    }

    /// Collects the leaves of `tree` (tree id `tid`) under `cell` at `depth0`; returns
    /// nothing, errors on a broken layout. `inner` gets each inner cell and whether it is
    /// in a lazy subtree.
    fn collect<'a>(
        &'a self,
        tree: &'a Tree,
        tid: usize,
        cell: Aabb,
        depth0: u32,
        leaves: &mut Vec<(LeafCell<'a>, u32, bool)>,
        inner: &mut Vec<(Aabb, bool)>,
    ) -> Result<(), KdValidationError> {
        let mut reached = 0usize;
        let mut stack = vec![(0usize, cell, depth0)];
        while let Some((i, cell, depth)) = stack.pop() {
            reached += 1;
            let n: KdNode = tree.nodes[i];
            if n.is_lazy() {
                let slot = &self.slots[n.slot()];
                match slot.tree.get() {
                    Some(sub) => self.collect(sub, n.slot() + 1, cell, depth, leaves, inner)?,
                    None => {
                        let count = slot.pending.refs.len();
                        leaves.push((
                            LeafCell {
                                cell,
                                ids: &[],
                                count,
                            },
                            depth,
                            true,
                        ));
                    }
                }
                continue;
            }
            if n.is_leaf() {
                if n.range().end > tree.ids.len() || tree.tris.len() != tree.ids.len() {
                    return Err(KdValidationError::BadRange { tree: tid, node: i });
                }
                leaves.push((
                    LeafCell {
                        cell,
                        ids: &tree.ids[n.range()],
                        count: n.range().len(),
                    },
                    depth,
                    false,
                ));
                continue;
            }
            let (axis, split) = (n.axis(), n.split());
            if !(split >= cell.min[axis] && split <= cell.max[axis]) {
                return Err(KdValidationError::SplitOutside {
                    tree: tid,
                    node: i,
                    axis,
                    split,
                });
            }
            let above = n.above() as usize;
            for child in [i + 1, above] {
                if child <= i || child >= tree.nodes.len() || (child == above && above <= i + 1) {
                    return Err(KdValidationError::BadChild {
                        tree: tid,
                        node: i,
                        child,
                    });
                }
            }
            inner.push((cell, tid != 0));
            let (mut lo, mut hi) = (cell, cell);
            lo.max[axis] = split;
            hi.min[axis] = split;
            stack.push((above, hi, depth + 1));
            stack.push((i + 1, lo, depth + 1));
        }
        if reached != tree.nodes.len() {
            return Err(KdValidationError::Unreached {
                tree: tid,
                reached,
                nodes: tree.nodes.len(),
            });
        }
        Ok(())
    }

    /// Size, shape and SAH cost of the tree as built so far.
    pub fn build_stats(&self) -> KdBuildStats {
        let Ok((leaves, inner_nodes, inner)) = self.leaves() else {
            return KdBuildStats::default();
        };
        let s = &self.settings;
        let root = self.cell.half_area().max(f32::MIN_POSITIVE);
        let mut out = KdBuildStats {
            inner_nodes,
            ..KdBuildStats::default()
        };
        let mut sah: f64 = inner
            .iter()
            .map(|(c, _)| f64::from(s.traversal_cost * c.half_area()))
            .sum();
        let mut nonempty = 0;
        for (leaf, depth, lazy) in &leaves {
            let n = leaf.count;
            out.leaves += 1;
            out.unbuilt += usize::from(*lazy);
            out.references += n;
            out.empty_leaves += usize::from(n == 0);
            nonempty += usize::from(n > 0);
            out.depth = out.depth.max(*depth);
            sah += f64::from(s.intersection_cost * n as f32 * leaf.cell.half_area());
        }
        out.refs_per_leaf = out.references as f32 / nonempty.max(1) as f32;
        out.sah_cost = (sah / f64::from(root)) as f32;
        let tree_bytes = |t: &Tree| t.nodes.len() * 8 + t.ids.len() * (4 + size_of::<Triangle>());
        out.bytes = tree_bytes(&self.main)
            + self.soup.len() * size_of::<Triangle>()
            + self
                .slots
                .iter()
                .map(|x| x.tree.get().map_or(x.pending.refs.len() * 28, tree_bytes))
                .sum::<usize>();
        out
    }

    /// Checks the layout and that every triangle is found where rays can hit it (see the
    /// module docs). Unbuilt lazy subtrees are built first.
    ///
    /// # Performance
    ///
    /// O(triangles × leaves): for tests.
    pub fn validate(&self) -> Result<(), kinetrace_engine::ValidationError> {
        self.check()
            .map_err(|e| kinetrace_engine::ValidationError::new("kd-tree", e))
    }

    /// [`KdTree::validate`]'s checks, the broken invariant as its own variant.
    fn check(&self) -> Result<(), KdValidationError> {
        self.build_all();
        let (leaves, _, _) = self.leaves()?;
        for (leaf, _, _) in &leaves {
            let shrink = Vec3::splat(1e-5 * self.scale);
            let inner = Aabb::new(leaf.cell.min + shrink, leaf.cell.max - shrink);
            if inner.is_empty() {
                continue;
            }
            for (i, t) in self.soup.iter().enumerate() {
                if t.iter().all(|p| p.is_finite())
                    && meets(t, &inner)
                    && !leaf.ids.contains(&(i as u32))
                {
                    return Err(KdValidationError::Missing {
                        prim: i as u32,
                        cell: leaf.cell,
                    });
                }
            }
        }
        for (i, t) in self.soup.iter().enumerate() {
            if !t.iter().all(|p| p.is_finite()) {
                continue;
            }
            // The sample points are rounded: a leaf counts when it holds them within a hair.
            let hair = Vec3::splat(1e-5 * self.scale);
            for point in samples(t) {
                let listed = leaves.iter().any(|(l, _, _)| {
                    let near = Aabb::new(l.cell.min - hair, l.cell.max + hair);
                    near.contains(point) && l.ids.contains(&(i as u32))
                });
                if !listed {
                    return Err(KdValidationError::Uncovered {
                        prim: i as u32,
                        point,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Corners, edge midpoints, centroid and a few interior points of `t`.
fn samples(t: &Triangle) -> Vec<Vec3> {
    let mut out = Vec::new();
    for (a, b) in [
        (0.0, 0.0),
        (1.0, 0.0),
        (0.0, 1.0),
        (0.5, 0.0),
        (0.5, 0.5),
        (0.0, 0.5),
        (1.0 / 3.0, 1.0 / 3.0),
        (0.1, 0.7),
        (0.6, 0.2),
    ] {
        out.push(t[0] + a * (t[1] - t[0]) + b * (t[2] - t[0]));
    }
    out
}

/// Whether `t` meets `cell` (f64 clipping, points on a face count).
fn meets(t: &Triangle, cell: &Aabb) -> bool {
    let mut poly: Vec<DVec3> = t.iter().map(|p| p.as_dvec3()).collect();
    for axis in 0..3 {
        for (plane, above) in [
            (f64::from(cell.min[axis]), true),
            (f64::from(cell.max[axis]), false),
        ] {
            let inside = |p: &DVec3| {
                if above {
                    p[axis] >= plane
                } else {
                    p[axis] <= plane
                }
            };
            let mut next = Vec::with_capacity(poly.len() + 1);
            for i in 0..poly.len() {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                if inside(&a) {
                    next.push(a);
                }
                if inside(&a) != inside(&b) {
                    let s = (plane - a[axis]) / (b[axis] - a[axis]);
                    next.push(a + s * (b - a));
                }
            }
            poly = next;
            if poly.is_empty() {
                return false;
            }
        }
    }
    true
}
