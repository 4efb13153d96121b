//! The build driver shared by the exact ([`exact`]) and the approximate ([`approx`]) builds:
//! the recursion with its termination (SAH leaf cost, depth limit), the depth-first node
//! layout, `rayon::join` on large subtrees, and the unbuilt subtrees of the lazy build.
//!
//! A build strategy is a [`NodeSet`]: the references of one node in whatever form its split
//! search needs (sorted events for the exact sweep, boxes for binning), which picks a split
//! and partitions itself into the two children.

pub(crate) mod approx;
pub(crate) mod exact;

use kinetrace_engine::{Aabb, Triangle};

use crate::node::KdNode;
use crate::sah::{Costs, Split};
use crate::{KdMode, KdSettings};

/// One reference: a triangle and its box clipped to the node's cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PrimRef {
    /// Index into the soup.
    pub id: u32,
    /// The part of its box inside the node's cell.
    pub bounds: Aabb,
}

/// How planes are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Strategy {
    /// Exact SAH over events carried through the build (Wald and Havran 2006).
    Exact,
    /// Sampled SAH (Hunt et al. 2006) with this many samples per axis.
    Approximate(u32),
    /// The spatial median of the longest axis down to two references (tests compare SAH
    /// trees with it).
    #[cfg_attr(
        not(test),
        expect(dead_code, reason = "only the tests build median trees")
    )]
    Median,
}

/// What the recursion needs besides the node.
pub(crate) struct Ctx<'a> {
    /// The soup.
    pub tris: &'a [Triangle],
    /// The settings.
    pub settings: &'a KdSettings,
    /// Their cost constants.
    pub costs: Costs,
    /// Plane choice.
    pub strategy: Strategy,
    /// Deepest level.
    pub max_depth: u32,
    /// Nodes with at most this many references become lazy slots (`None`: build all).
    pub lazy_below: Option<usize>,
    /// Subtrees with at least this many references are built in parallel (`usize::MAX`
    /// for a lazy subtree, built on a tracing thread, which must not pick up other rayon
    /// work while it holds its packet scratch).
    pub parallel_threshold: usize,
}

impl<'a> Ctx<'a> {
    /// The context of a build over `tris` with `settings` (`n` triangles for the depth limit).
    pub fn new(tris: &'a [Triangle], settings: &'a KdSettings, n: usize) -> Self {
        let strategy = match settings.mode {
            KdMode::Exact => Strategy::Exact,
            KdMode::Approximate { samples } => Strategy::Approximate(samples.max(1)),
        };
        Self {
            tris,
            settings,
            costs: Costs::of(settings),
            strategy,
            max_depth: settings.depth_limit(n),
            lazy_below: settings.lazy.then_some(settings.lazy_below),
            parallel_threshold: settings.parallel_threshold,
        }
    }
}

/// A node's references in a strategy's form.
pub(crate) trait NodeSet: Sized + Send {
    /// References held.
    fn len(&self) -> usize;
    /// The cheapest split of `cell`, if any split beats a leaf.
    fn choose(&self, cell: &Aabb, ctx: &Ctx) -> Option<Split>;
    /// The references of the two children of `cell` split by `split`.
    fn partition(self, split: &Split, cell: &Aabb, ctx: &Ctx) -> (Self, Self);
    /// The triangles referenced (each once).
    fn ids(&self) -> Vec<u32>;
    /// The references with their boxes.
    fn refs(&self) -> Vec<PrimRef>;
}

/// A subtree whose build waits for the first ray that reaches it.
#[derive(Clone, Debug)]
pub(crate) struct Pending {
    /// Its references.
    pub refs: Vec<PrimRef>,
    /// Its cell.
    pub cell: Aabb,
    /// Its depth in the whole tree.
    pub depth: u32,
}

/// A built (sub)tree: nodes depth-first (root 0), the references its leaves index, and the
/// lazy subtrees its lazy leaves name.
#[derive(Clone, Debug, Default)]
pub(crate) struct Built {
    /// Nodes, root first.
    pub nodes: Vec<KdNode>,
    /// Triangle indices, leaf by leaf.
    pub ids: Vec<u32>,
    /// Unbuilt subtrees.
    pub pending: Vec<Pending>,
}

impl Built {
    /// Appends `other` (built apart, indices from 0) at the end.
    fn append(&mut self, other: Built) {
        let (n, r, s) = (
            self.nodes.len() as u32,
            self.ids.len() as u32,
            self.pending.len() as u32,
        );
        self.nodes
            .extend(other.nodes.into_iter().map(|x| x.relocated(n, r, s)));
        self.ids.extend(other.ids);
        self.pending.extend(other.pending);
    }
}

/// Splits `cell` at `split`: `(below, above)`.
pub(crate) fn child_cells(cell: &Aabb, split: &Split) -> (Aabb, Aabb) {
    let (mut lo, mut hi) = (*cell, *cell);
    lo.max[split.axis] = split.pos;
    hi.min[split.axis] = split.pos;
    (lo, hi)
}

/// Builds the tree of `refs` in `cell`, starting at `depth`.
pub(crate) fn build(refs: Vec<PrimRef>, cell: Aabb, depth: u32, ctx: &Ctx) -> Built {
    let mut out = Built::default();
    match ctx.strategy {
        Strategy::Exact => {
            let parallel = ctx.parallel_threshold != usize::MAX;
            node(
                exact::EventSet::new(refs, parallel),
                cell,
                depth,
                ctx,
                &mut out,
            )
        }
        Strategy::Approximate(_) | Strategy::Median => {
            node(approx::RefSet { refs }, cell, depth, ctx, &mut out)
        }
    }
    out
}

/// Builds one node and its subtree into `out`.
fn node<S: NodeSet>(set: S, cell: Aabb, depth: u32, ctx: &Ctx, out: &mut Built) {
    let n = set.len();
    if ctx.lazy_below.is_some_and(|b| n <= b) && n > 0 {
        out.nodes.push(KdNode::lazy(out.pending.len() as u32));
        out.pending.push(Pending {
            refs: set.refs(),
            cell,
            depth,
        });
        return;
    }
    let split = (n > 0 && depth < ctx.max_depth)
        .then(|| set.choose(&cell, ctx))
        .flatten();
    let Some(split) = split else {
        out.nodes.push(KdNode::leaf(out.ids.len() as u32, n as u32));
        out.ids.extend(set.ids());
        return;
    };
    let (lc, rc) = child_cells(&cell, &split);
    let (l, r) = set.partition(&split, &cell, ctx);
    let me = out.nodes.len();
    out.nodes.push(KdNode::default());
    if n >= ctx.parallel_threshold {
        let apart = |s: S, c: Aabb| {
            let mut b = Built::default();
            node(s, c, depth + 1, ctx, &mut b);
            b
        };
        let (bl, br) = rayon::join(|| apart(l, lc), || apart(r, rc));
        out.append(bl);
        let above = out.nodes.len() as u32;
        out.append(br);
        out.nodes[me] = KdNode::inner(split.axis, split.pos, above);
    } else {
        node(l, lc, depth + 1, ctx, out);
        let above = out.nodes.len() as u32;
        node(r, rc, depth + 1, ctx, out);
        out.nodes[me] = KdNode::inner(split.axis, split.pos, above);
    }
}

/// The box of a straddling reference on one side of a plane: the triangle clipped to the
/// child cell (perfect splits), or its box cut by the cell.
#[inline]
pub(crate) fn side_box(ctx: &Ctx, id: u32, bounds: &Aabb, child: &Aabb) -> Aabb {
    if ctx.settings.clip {
        crate::clip::clipped_bounds(&ctx.tris[id as usize], child)
    } else {
        let b = Aabb::new(bounds.min.max(child.min), bounds.max.min(child.max));
        if b.is_empty() { Aabb::EMPTY } else { b }
    }
}
