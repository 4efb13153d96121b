//! The per-object strategy choice: which kind of structure each mesh entity is traced through
//! ([`Structure`]), from [`AccelSettings`] and, in auto mode, from how its BVH has been
//! updating ([`RebuildHistory`]).

use bevy_ecs::prelude::*;
use kinetrace_engine::{
    AccelKind, AccelMode, AccelSettings, FrameStats, PosedVertices, RebuildHistory, Structure,
    TraceMesh, UpdateAction,
};

/// What the choice reads of a mesh entity.
type ChoiceRow = (
    Entity,
    Option<&'static Structure>,
    Has<PosedVertices>,
    Option<&'static RebuildHistory>,
    Has<Candidate>,
    Has<kinetrace_engine::AlphaMasked>,
);

/// Marks a deforming object auto's rule found its BVH rebuilding often: it takes part in
/// the trial and gets the kind the trial chose.
#[derive(Component, Debug, Clone, Copy)]
pub struct Candidate;

/// Where auto's trial stands ([`AccelSettings`] describes the rule).
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct AutoTrial {
    /// The state.
    pub state: TrialState,
    /// Median frame time (update + primary + shadow, ms) of each kind tried, in trial order.
    pub medians: Vec<(AccelKind, f64)>,
}

/// The states of [`AutoTrial`].
#[derive(Debug, Clone, Default, PartialEq)]
pub enum TrialState {
    /// No candidate yet: everything on the BVH.
    #[default]
    Waiting,
    /// Candidates traced through `kind`: `frame` frames done (the first one switches and is
    /// not measured), the measured frame times so far.
    Trying {
        /// The kind being measured.
        kind: AccelKind,
        /// Frames done with it.
        frame: u32,
        /// Measured frame times.
        totals: Vec<f64>,
    },
    /// The trial is over: candidates keep `kind`.
    Decided(AccelKind),
}

impl AutoTrial {
    /// The kind candidates are traced through now.
    pub fn kind(&self) -> AccelKind {
        match &self.state {
            TrialState::Waiting => AccelKind::Bvh,
            TrialState::Trying { kind, .. } | TrialState::Decided(kind) => *kind,
        }
    }
}

/// Writes each mesh entity's [`Structure`] (only where it changes, so that the structure
/// plugins' change detection sees real changes only), marking auto's candidates and starting
/// its trial when the first one appears.
pub(crate) fn choose_structures(
    mut commands: Commands,
    settings: Res<AccelSettings>,
    mut trial: ResMut<AutoTrial>,
    rows: Query<ChoiceRow, With<TraceMesh>>,
) {
    if let AccelMode::Fixed(kind) = settings.mode {
        for (entity, current, .., masked) in &rows {
            // Masks are traced through the BVH only.
            let want = if masked {
                AccelKind::Bvh
            } else {
                settings.fixed_or_bvh(kind)
            };
            if current.map(|s| s.0) != Some(want) {
                commands.entity(entity).insert(Structure(want));
            }
        }
        return;
    }
    let mut any = false;
    for (entity, current, deforming, history, marked, masked) in &rows {
        let candidate = !masked && deforming && (marked || is_candidate(&settings, history));
        if candidate && !marked {
            commands.entity(entity).insert(Candidate);
        }
        any |= candidate;
        let want = if candidate {
            trial.kind()
        } else {
            AccelKind::Bvh
        };
        if current.map(|s| s.0) != Some(want) {
            commands.entity(entity).insert(Structure(want));
        }
    }
    // Candidates switch next frame; this one is counted as the switch.
    if any
        && trial.state == TrialState::Waiting
        && let Some(&kind) = settings.available.iter().next()
    {
        trial.state = TrialState::Trying {
            kind,
            frame: 0,
            totals: Vec::new(),
        };
    }
}

/// True when a deforming object's BVH history makes it a candidate for auto's trial.
pub fn is_candidate(settings: &AccelSettings, history: Option<&RebuildHistory>) -> bool {
    let n = settings.trial_after_rebuilds;
    n > 0
        && settings.available.len() > 1
        && history.is_some_and(|h| {
            h.updates >= AccelSettings::HISTORY && h.rebuilds(AccelSettings::HISTORY) >= n
        })
}

/// Counts this frame into auto's trial (after the trace stage timed it): the first frame of
/// each kind switches and is not measured; after [`AccelSettings::trial_frames`] measured
/// ones the next available kind is tried, and after the last the fastest is kept.
pub(crate) fn record_trial(
    settings: Res<AccelSettings>,
    stats: Res<FrameStats>,
    mut trial: ResMut<AutoTrial>,
) {
    let AutoTrial { state, medians } = &mut *trial;
    let TrialState::Trying {
        kind,
        frame,
        totals,
    } = state
    else {
        return;
    };
    *frame += 1;
    if *frame > 1 {
        totals.push(stats.update_ms + stats.primary_ms + stats.shadow_ms);
    }
    if (totals.len() as u32) < settings.trial_frames.max(1) {
        return;
    }
    totals.sort_by(f64::total_cmp);
    medians.push((*kind, totals[totals.len() / 2]));
    let next = settings.available.iter().find(|&&k| k > *kind).copied();
    *state = match next {
        Some(kind) => TrialState::Trying {
            kind,
            frame: 0,
            totals: Vec::new(),
        },
        None => TrialState::Decided(decide(medians, settings.switch_margin)),
    };
}

/// Auto's decision on the trial's medians (frame ms per kind): the kind with the lowest
/// median, unless the BVH's is within `margin` of it (a fraction of the BVH's): the BVH then
/// stays. No medians: the BVH.
pub fn decide(medians: &[(AccelKind, f64)], margin: f64) -> AccelKind {
    let Some(&(best, ms)) = medians.iter().min_by(|a, b| a.1.total_cmp(&b.1)) else {
        return AccelKind::Bvh;
    };
    match medians.iter().find(|m| m.0 == AccelKind::Bvh) {
        Some(&(_, bvh)) if ms > bvh * (1.0 - margin) => AccelKind::Bvh,
        _ => best,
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
        let rebuilt = matches!(o.action, UpdateAction::Rebuild | UpdateAction::Restructure);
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

    fn settings(kinds: &[AccelKind], n: u32) -> AccelSettings {
        AccelSettings {
            mode: AccelMode::Auto,
            trial_after_rebuilds: n,
            trial_frames: 3,
            switch_margin: 0.1,
            available: kinds.iter().copied().collect(),
        }
    }

    fn history(rebuilds: &[bool]) -> RebuildHistory {
        let mut h = RebuildHistory::default();
        rebuilds.iter().for_each(|&r| h.push(r));
        h
    }

    #[test]
    fn candidates_are_objects_whose_bvh_keeps_being_rebuilt() {
        let s = settings(&[AccelKind::Bvh, AccelKind::Grid], 4);
        let often = history(&[true, true, false, true, false, true, false, false]);
        let seldom = history(&[true, false, false, true, false, false, false, true]);
        assert!(is_candidate(&s, Some(&often)));
        assert!(!is_candidate(&s, Some(&seldom)));
        assert!(!is_candidate(&s, None));
        // Not before a full history, not without another kind, not with the rule off.
        assert!(!is_candidate(&s, Some(&history(&[true; 7]))));
        assert!(!is_candidate(&settings(&[AccelKind::Bvh], 4), Some(&often)));
        assert!(!is_candidate(
            &settings(&[AccelKind::Bvh, AccelKind::Grid], 0),
            Some(&often)
        ));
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

    /// Runs the trial over frames whose time is `ms(kind)`; returns its end state.
    fn run_trial(kinds: &[AccelKind], ms: impl Fn(AccelKind) -> f64) -> AutoTrial {
        let mut world = World::new();
        world.insert_resource(settings(kinds, 4));
        world.insert_resource(FrameStats::default());
        world.insert_resource(AutoTrial {
            state: TrialState::Trying {
                kind: kinds[0],
                frame: 0,
                totals: Vec::new(),
            },
            medians: Vec::new(),
        });
        let mut sys = IntoSystem::into_system(record_trial);
        sys.initialize(&mut world);
        for _ in 0..40 {
            let kind = world.resource::<AutoTrial>().kind();
            world.resource_mut::<FrameStats>().primary_ms = ms(kind);
            sys.run((), &mut world).unwrap();
        }
        world.resource::<AutoTrial>().clone()
    }

    #[test]
    fn the_trial_measures_every_kind_and_keeps_the_fastest() {
        let kinds = [AccelKind::Bvh, AccelKind::Grid, AccelKind::KdTree];
        let t = run_trial(&kinds, |k| match k {
            AccelKind::Bvh => 10.0,
            AccelKind::Grid => 7.0,
            AccelKind::KdTree => 12.0,
        });
        assert_eq!(t.state, TrialState::Decided(AccelKind::Grid));
        assert_eq!(
            t.medians,
            [
                (AccelKind::Bvh, 10.0),
                (AccelKind::Grid, 7.0),
                (AccelKind::KdTree, 12.0)
            ]
        );
        let t = run_trial(&kinds[..2], |k| if k == AccelKind::Bvh { 5.0 } else { 9.0 });
        assert_eq!(t.state, TrialState::Decided(AccelKind::Bvh));
    }

    #[test]
    fn another_kind_must_beat_the_bvh_by_the_margin() {
        let kinds = [AccelKind::Bvh, AccelKind::Grid, AccelKind::KdTree];
        // 5 % faster than the BVH: within the 10 % margin, the BVH stays.
        let t = run_trial(&kinds, |k| match k {
            AccelKind::Bvh => 10.0,
            AccelKind::Grid => 9.5,
            AccelKind::KdTree => 12.0,
        });
        assert_eq!(t.state, TrialState::Decided(AccelKind::Bvh));
        // 15 % faster: it takes over.
        let t = run_trial(&kinds, |k| match k {
            AccelKind::Bvh => 10.0,
            AccelKind::Grid => 12.0,
            AccelKind::KdTree => 8.5,
        });
        assert_eq!(t.state, TrialState::Decided(AccelKind::KdTree));
        // Nothing measured: the BVH.
        assert_eq!(decide(&[], 0.1), AccelKind::Bvh);
        // No BVH in the trial: the fastest.
        assert_eq!(
            decide(&[(AccelKind::Grid, 9.0), (AccelKind::KdTree, 8.9)], 0.1),
            AccelKind::KdTree
        );
    }
}
