//! Structural checks of a built tree, as parry's `assert_well_formed` and tinybvh's
//! `BVH::Validate` do: every invariant the traversal and a later refit rely on, returned as
//! a message rather than a panic so that tests can report the case that broke it.

use kinetrace_engine::{Aabb, Triangle, ValidationError};

use crate::Bvh;
use crate::build_binned::MAX_DEPTH;
use crate::node::{BvhNode, PAD_NODE};
use crate::wide::{EMPTY_CHILD, LEAF_BIT, WIDTH, WideBvh, leaf_ref};

/// Checks a node array over `prim_count` primitives whose boxes `prim_box` gives (`None`
/// for a primitive with a non-finite corner, which is exempt from containment).
pub(crate) fn validate_tree(
    nodes: &[BvhNode],
    ratios: &[f32],
    prim_count: usize,
    prim_box: impl Fn(usize) -> Option<Aabb>,
) -> Result<(), String> {
    if nodes.is_empty() {
        return if prim_count == 0 && ratios.is_empty() {
            Ok(())
        } else {
            Err(format!(
                "no nodes but {prim_count} primitives and {} ratios",
                ratios.len()
            ))
        };
    }
    check_shape(nodes, ratios)?;
    let mut covered = vec![false; prim_count];
    let mut next_pair = 2u32;
    let mut stack = vec![(0usize, 1usize)];
    while let Some((i, depth)) = stack.pop() {
        let n = &nodes[i];
        check_node_box(i, n)?;
        if depth > MAX_DEPTH {
            return Err(format!("node {i} at depth {depth} > {MAX_DEPTH}"));
        }
        if n.is_leaf() {
            check_leaf(i, n, &mut covered, &prim_box)?;
            if !(ratios[i].is_finite() && ratios[i] > 0.0) {
                return Err(format!("leaf {i} has ratio {}", ratios[i]));
            }
            continue;
        }
        check_inner(nodes, ratios, i, next_pair)?;
        next_pair += 2;
        stack.push((n.left_first as usize + 1, depth + 1));
        stack.push((n.left_first as usize, depth + 1));
    }
    // Each pair placed where the depth-first walk expected it, so `next_pair` counts the
    // nodes reached.
    if next_pair as usize != nodes.len() {
        return Err(format!(
            "{next_pair} of {} nodes reachable from the root",
            nodes.len()
        ));
    }
    if let Some(p) = covered.iter().position(|&c| !c) {
        return Err(format!("primitive slot {p} is in no leaf"));
    }
    Ok(())
}

/// Whole pairs, one ratio per node, node 1 the padding node.
fn check_shape(nodes: &[BvhNode], ratios: &[f32]) -> Result<(), String> {
    if !nodes.len().is_multiple_of(2) {
        return Err(format!("{} nodes: not whole pairs", nodes.len()));
    }
    if ratios.len() != nodes.len() {
        return Err(format!("{} ratios for {} nodes", ratios.len(), nodes.len()));
    }
    if nodes[1] != PAD_NODE {
        return Err(format!("node 1 is not the padding node: {:?}", nodes[1]));
    }
    Ok(())
}

/// Inner node `i`: children where the depth-first layout puts them (`expected`), inside
/// its box, and a positive build ratio.
fn check_inner(nodes: &[BvhNode], ratios: &[f32], i: usize, expected: u32) -> Result<(), String> {
    let n = &nodes[i];
    let l = n.left_first;
    if l != expected {
        return Err(format!(
            "node {i}: children at {l}, depth-first layout puts them at {expected}"
        ));
    }
    if l as usize + 1 >= nodes.len() {
        return Err(format!(
            "node {i}: children at {l} past the end ({})",
            nodes.len()
        ));
    }
    for c in [l as usize, l as usize + 1] {
        let child = nodes[c].aabb();
        if !contains(&n.aabb(), &child) {
            return Err(format!(
                "node {i}: child {c} {child:?} sticks out of {:?}",
                n.aabb()
            ));
        }
    }
    if !(ratios[i] > 0.0 && ratios[i].is_finite()) {
        return Err(format!("inner node {i} has ratio {}", ratios[i]));
    }
    Ok(())
}

fn check_node_box(i: usize, n: &BvhNode) -> Result<(), String> {
    let b = n.aabb();
    if !(b.min.is_finite() && b.max.is_finite()) || b.is_empty() {
        return Err(format!("node {i} has a bad box {b:?}"));
    }
    Ok(())
}

fn check_leaf(
    i: usize,
    n: &BvhNode,
    covered: &mut [bool],
    prim_box: &impl Fn(usize) -> Option<Aabb>,
) -> Result<(), String> {
    let range = n.prim_range();
    if range.end > covered.len() {
        return Err(format!(
            "leaf {i}: primitives {range:?} past {}",
            covered.len()
        ));
    }
    for p in range {
        if std::mem::replace(&mut covered[p], true) {
            return Err(format!("leaf {i}: primitive slot {p} is in two leaves"));
        }
        if let Some(b) = prim_box(p)
            && !contains(&n.aabb(), &b)
        {
            return Err(format!(
                "leaf {i}: primitive slot {p} {b:?} outside {:?}",
                n.aabb()
            ));
        }
    }
    Ok(())
}

fn contains(outer: &Aabb, inner: &Aabb) -> bool {
    inner.min.cmpge(outer.min).all() && inner.max.cmple(outer.max).all()
}

/// Checks that `ids` is a permutation of `0..ids.len()`.
pub(crate) fn validate_permutation(ids: &[u32]) -> Result<(), String> {
    let mut seen = vec![false; ids.len()];
    for (slot, &id) in ids.iter().enumerate() {
        let Some(s) = seen.get_mut(id as usize) else {
            return Err(format!("slot {slot} names primitive {id} of {}", ids.len()));
        };
        if std::mem::replace(s, true) {
            return Err(format!(
                "primitive {id} appears twice (again at slot {slot})"
            ));
        }
    }
    Ok(())
}

/// The box of a triangle, `None` when a corner is not finite.
pub(crate) fn triangle_box(t: &Triangle) -> Option<Aabb> {
    t.iter()
        .all(|p| p.is_finite())
        .then(|| Aabb::from_points(t.iter().copied()))
}

impl Bvh {
    /// Checks every invariant: pairs of nodes laid out depth-first with children after
    /// parents, node 1 the padding node, children inside their parent's box, every (finite)
    /// triangle inside its leaf's box, each triangle in exactly one leaf, `prim_ids` a
    /// permutation, depth within the traversal stack, build ratios set on inner nodes only.
    pub fn validate(&self) -> Result<(), ValidationError> {
        self.check().map_err(|p| ValidationError::new("BVH", p))
    }

    /// [`Bvh::validate`]'s checks, the problem as text.
    fn check(&self) -> Result<(), String> {
        let tris = self.triangles();
        if self.prim_ids().len() != tris.len() {
            return Err(format!(
                "{} ids for {} triangles",
                self.prim_ids().len(),
                tris.len()
            ));
        }
        validate_permutation(self.prim_ids())?;
        validate_tree(self.nodes(), self.sah_ratios(), tris.len(), |i| {
            triangle_box(&tris[i])
        })?;
        validate_wide(self.wide(), tris, self.prim_ids())?;
        if let Some(root) = self.nodes().first()
            && root.aabb() != self.bounds()
        {
            return Err(format!(
                "bounds {:?} differ from the root's {:?}",
                self.bounds(),
                root.aabb()
            ));
        }
        Ok(())
    }

    /// [`Bvh::validate`], and that the leaf-order triangles are `input` permuted by
    /// `prim_ids`.
    pub fn validate_against(&self, input: &[Triangle]) -> Result<(), ValidationError> {
        self.check_against(input)
            .map_err(|p| ValidationError::new("BVH", p))
    }

    /// [`Bvh::validate_against`]'s checks, the problem as text.
    fn check_against(&self, input: &[Triangle]) -> Result<(), String> {
        self.check()?;
        if input.len() != self.len() {
            return Err(format!(
                "{} triangles built from {} inputs",
                self.len(),
                input.len()
            ));
        }
        for (slot, (t, &id)) in self.triangles().iter().zip(self.prim_ids()).enumerate() {
            let want = input[id as usize];
            if !same_bits(t, &want) {
                return Err(format!("slot {slot} holds {t:?}, input {id} is {want:?}"));
            }
        }
        Ok(())
    }
}

/// Checks the wide copy: children after parents, every child's contents inside the
/// child's box, and every triangle in exactly one block lane, equal to its leaf-order copy.
fn validate_wide(w: &WideBvh, tris: &[Triangle], ids: &[u32]) -> Result<(), String> {
    if w.nodes.is_empty() {
        return if tris.is_empty() && w.blocks.is_empty() {
            Ok(())
        } else {
            Err("wide copy empty for a non-empty BVH".into())
        };
    }
    let mut slot_of = vec![u32::MAX; ids.len()];
    for (slot, &id) in ids.iter().enumerate() {
        slot_of[id as usize] = slot as u32;
    }
    let mut seen = vec![false; tris.len()];
    for (i, node) in w.nodes.iter().enumerate() {
        for lane in 0..WIDTH {
            let r = node.child[lane];
            if r == EMPTY_CHILD {
                continue;
            }
            let (min, max) = node.child_box(lane);
            let outer = Aabb::new(min, max);
            if r & LEAF_BIT == 0 {
                let c = r as usize;
                if c <= i || c >= w.nodes.len() {
                    return Err(format!("wide node {i} lane {lane}: child {c} out of order"));
                }
                for k in 0..WIDTH {
                    let (cmin, cmax) = w.nodes[c].child_box(k);
                    if w.nodes[c].child[k] != EMPTY_CHILD
                        && !contains(&outer, &Aabb::new(cmin, cmax))
                    {
                        return Err(format!("wide node {c} lane {k} outside its parent's box"));
                    }
                }
                continue;
            }
            let (block, count) = leaf_ref(r);
            let b = w
                .blocks
                .get(block)
                .ok_or(format!("wide node {i}: block {block} missing"))?;
            for l in 0..count as usize {
                let id = b.ids[l] as usize;
                let slot = *slot_of
                    .get(id)
                    .ok_or(format!("block {block} lane {l}: id {id}"))?
                    as usize;
                if std::mem::replace(&mut seen[slot], true) {
                    return Err(format!("triangle {id} in two blocks"));
                }
                if !same_bits(&b.triangle(l), &tris[slot]) {
                    return Err(format!("block {block} lane {l} differs from triangle {id}"));
                }
                if let Some(tb) = triangle_box(&tris[slot])
                    && !contains(&outer, &tb)
                {
                    return Err(format!("triangle {id} outside its wide leaf box"));
                }
            }
        }
    }
    match seen.iter().position(|&s| !s) {
        Some(p) => Err(format!("leaf-order triangle {p} in no block")),
        None => Ok(()),
    }
}

/// Bit-for-bit equality (NaN corners included).
fn same_bits(a: &Triangle, b: &Triangle) -> bool {
    a.iter()
        .zip(b)
        .all(|(p, q)| p.to_array().map(f32::to_bits) == q.to_array().map(f32::to_bits))
}
