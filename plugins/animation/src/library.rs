//! The scene's clips and which of them play, and the protocol's time: `t = f / fps` wrapped
//! (fmod) at the longest playing clip's end.

use bevy_ecs::prelude::*;
use kinetrace_engine::FrameClock;

use crate::AnimationError;

/// One clip (a glTF animation).
#[derive(Clone, Debug, PartialEq)]
pub struct ClipInfo {
    /// The animation's name, or `animation N` when it has none.
    pub name: String,
    /// Its last key time over all its samplers, in seconds.
    pub duration: f32,
}

/// The scene's clips and the one that plays (`None`: all of them, together).
///
/// ```
/// use kinetrace_animation::{AnimationLibrary, ClipInfo};
///
/// let mut library = AnimationLibrary {
///     clips: vec![
///         ClipInfo { name: "Walk".into(), duration: 1.0 },
///         ClipInfo { name: "Run".into(), duration: 0.5 },
///     ],
///     active: None,
/// };
/// assert_eq!(library.duration(), 1.0);
/// library.select("Run").unwrap();
/// assert_eq!((library.active, library.duration()), (Some(1), 0.5));
/// assert!(library.select("Fly").unwrap_err().to_string().contains("0 \"Walk\""));
/// ```
#[derive(Resource, Clone, Debug, Default, PartialEq)]
pub struct AnimationLibrary {
    /// The clips, in glTF animation order.
    pub clips: Vec<ClipInfo>,
    /// The clip that plays, or `None` for all of them.
    pub active: Option<usize>,
}

impl AnimationLibrary {
    /// All `clips`, all playing.
    pub fn new(clips: Vec<ClipInfo>) -> Self {
        Self {
            clips,
            active: None,
        }
    }

    /// True when there is anything to animate.
    pub fn has_clips(&self) -> bool {
        !self.clips.is_empty()
    }

    /// True when the tracks of clip `clip` play.
    pub fn plays(&self, clip: u32) -> bool {
        self.active.is_none_or(|active| active == clip as usize)
    }

    /// The longest end time over the clips that play (0 when none does).
    pub fn duration(&self) -> f32 {
        self.clips
            .iter()
            .enumerate()
            .filter(|(i, _)| self.plays(*i as u32))
            .map(|(_, clip)| clip.duration)
            .fold(0.0, f32::max)
    }

    /// Animation time for clock time `seconds`: wrapped at [`Self::duration`].
    pub fn time_at(&self, seconds: f64) -> f64 {
        wrap_time(seconds, self.duration())
    }

    /// The index of the clip named `name_or_index`, else of the clip at that index.
    pub fn find(&self, name_or_index: &str) -> Option<usize> {
        self.clips
            .iter()
            .position(|clip| clip.name == name_or_index)
            .or_else(|| {
                name_or_index
                    .trim()
                    .parse::<usize>()
                    .ok()
                    .filter(|&i| i < self.clips.len())
            })
    }

    /// Play only the clip named (or numbered) `name_or_index`; the error lists the clips.
    pub fn select(&mut self, name_or_index: &str) -> Result<(), AnimationError> {
        let index = self
            .find(name_or_index)
            .ok_or_else(|| AnimationError::UnknownClip {
                requested: name_or_index.to_owned(),
                available: self.available(),
            })?;
        self.active = Some(index);
        Ok(())
    }

    /// Play all clips together (the protocol's default).
    pub fn play_all(&mut self) {
        self.active = None;
    }

    /// Run condition of [`animate_nodes`](crate::animate_nodes): there are clips, and the clock
    /// runs or the choice of clip just changed.
    pub fn should_run(library: Res<Self>, clock: Res<FrameClock>) -> bool {
        library.has_clips() && (!clock.paused || library.is_changed())
    }

    fn available(&self) -> String {
        if self.clips.is_empty() {
            return "none".to_owned();
        }
        let names: Vec<String> = self
            .clips
            .iter()
            .enumerate()
            .map(|(i, clip)| format!("{i} {:?}", clip.name))
            .collect();
        names.join(", ")
    }
}

/// `seconds` wrapped into `[0, duration)` with fmod; 0 when `duration` is not positive.
pub fn wrap_time(seconds: f64, duration: f32) -> f64 {
    if duration > 0.0 {
        seconds % f64::from(duration)
    } else {
        0.0
    }
}
