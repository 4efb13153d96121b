//! The per-object strategy choice: which kind of structure each mesh entity is traced through
//! ([`Structure`]), from [`AccelSettings`] and, in auto mode, from how its BVH has been
//! updating ([`RebuildHistory`]).

use bevy_ecs::prelude::*;
use kinetrace_engine::{
    AccelKind, AccelMode, AccelSettings, FrameStats, Mesh, PosedVertices, RebuildHistory,
    Structure, UpdateAction,
};

/// What the choice reads of a mesh entity.
type ChoiceRow = (
    Entity,
    Option<&'static Structure>,
    Has<PosedVertices>,
    Option<&'static RebuildHistory>,
);

/// Entities whose choice may change: new ones, ones that started or stopped deforming, ones
/// whose BVH history moved, or every one when the settings changed.
type ChoiceFilter = (
    With<Mesh>,
    Or<(
        Without<Structure>,
        Changed<RebuildHistory>,
        Added<PosedVertices>,
    )>,
);

/// Writes each mesh entity's [`Structure`] (only where it changes, so that the structure
/// plugins' change detection sees real changes only).
pub(crate) fn choose_structures(
    mut commands: Commands,
    settings: Res<AccelSettings>,
    changed: Query<ChoiceRow, ChoiceFilter>,
    all: Query<ChoiceRow, With<Mesh>>,
) {
    type Row<'a> = (
        Entity,
        Option<&'a Structure>,
        bool,
        Option<&'a RebuildHistory>,
    );
    let mut write = |(entity, current, deforming, history): Row<'_>| {
        let want = choose(&settings, current.map(|s| s.0), deforming, history);
        if current.map(|s| s.0) != Some(want) {
            commands.entity(entity).insert(Structure(want));
        }
    };
    if settings.is_changed() {
        all.iter().for_each(&mut write);
    } else {
        changed.iter().for_each(&mut write);
    }
}

/// One entity's kind: a fixed mode's (or the BVH where that kind's plugin is missing); in
/// auto mode the BVH, except for a deforming object whose BVH was rebuilt often enough
/// lately (auto's rule, [`AccelSettings::grid_after_rebuilds`]), which moves to a grid and
/// stays there while it deforms.
pub fn choose(
    settings: &AccelSettings,
    current: Option<AccelKind>,
    deforming: bool,
    history: Option<&RebuildHistory>,
) -> AccelKind {
    match settings.mode {
        AccelMode::Fixed(kind) => settings.fixed_or_bvh(kind),
        AccelMode::Auto => {
            let grid = settings.available.contains(&AccelKind::Grid);
            let n = settings.grid_after_rebuilds;
            if !deforming || !grid || n == 0 {
                AccelKind::Bvh
            } else if current == Some(AccelKind::Grid)
                || history.is_some_and(|h| h.rebuilds(AccelSettings::HISTORY) >= n)
            {
                AccelKind::Grid
            } else {
                AccelKind::Bvh
            }
        }
    }
}

/// Records this frame's BVH updates of deforming objects into their [`RebuildHistory`]
/// (at the start of `Stage::Trace`, once every structure is up to date).
pub(crate) fn record_rebuilds(
    mut commands: Commands,
    stats: Res<FrameStats>,
    mut histories: Query<&mut RebuildHistory>,
) {
    for o in stats
        .objects
        .iter()
        .filter(|o| o.structure == AccelKind::Bvh)
    {
        let rebuilt = o.action == UpdateAction::Rebuild;
        match histories.get_mut(o.entity) {
            Ok(mut h) => h.push(rebuilt),
            Err(_) => {
                let mut h = RebuildHistory::default();
                h.push(rebuilt);
                if let Ok(mut e) = commands.get_entity(o.entity) {
                    e.insert(h);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(mode: AccelMode, kinds: &[AccelKind], n: u32) -> AccelSettings {
        AccelSettings {
            mode,
            grid_after_rebuilds: n,
            available: kinds.iter().copied().collect(),
        }
    }

    fn history(rebuilds: &[bool]) -> RebuildHistory {
        let mut h = RebuildHistory::default();
        rebuilds.iter().for_each(|&r| h.push(r));
        h
    }

    #[test]
    fn fixed_modes_fall_back_to_the_bvh_without_their_plugin() {
        let s = settings(AccelMode::Fixed(AccelKind::Grid), &[AccelKind::Bvh], 0);
        assert_eq!(choose(&s, None, true, None), AccelKind::Bvh);
        let s = settings(
            AccelMode::Fixed(AccelKind::KdTree),
            &[AccelKind::Bvh, AccelKind::KdTree],
            0,
        );
        assert_eq!(choose(&s, None, false, None), AccelKind::KdTree);
    }

    #[test]
    fn auto_moves_often_rebuilt_deforming_objects_to_a_grid_and_keeps_them_there() {
        let s = settings(AccelMode::Auto, &[AccelKind::Bvh, AccelKind::Grid], 6);
        let often = history(&[true, true, false, true, true, true, true, true]);
        let seldom = history(&[true, false, false, true, false, false, true, true]);
        assert_eq!(choose(&s, None, true, Some(&often)), AccelKind::Grid);
        assert_eq!(choose(&s, None, true, Some(&seldom)), AccelKind::Bvh);
        assert_eq!(choose(&s, None, false, Some(&often)), AccelKind::Bvh);
        assert_eq!(
            choose(&s, Some(AccelKind::Grid), true, Some(&seldom)),
            AccelKind::Grid
        );
        // Never without the grid plugin, nor with the rule off.
        let s = settings(AccelMode::Auto, &[AccelKind::Bvh], 6);
        assert_eq!(choose(&s, None, true, Some(&often)), AccelKind::Bvh);
        let s = settings(AccelMode::Auto, &[AccelKind::Bvh, AccelKind::Grid], 0);
        assert_eq!(choose(&s, None, true, Some(&often)), AccelKind::Bvh);
    }

    #[test]
    fn history_counts_the_last_updates_only() {
        let mut h = history(&[true; 8]);
        for _ in 0..3 {
            h.push(false);
        }
        assert_eq!(h.rebuilds(AccelSettings::HISTORY), 5);
        assert_eq!(h.rebuilds(3), 0);
        assert_eq!(h.updates, 11);
    }
}
