//! Generators and checks shared by the tests: the engine's toolkit
//! (`kinetrace_engine::testing`, re-exported) and the builds every check runs.

pub use kinetrace_engine::testing::{
    Rng, arb_rays_for, arb_triangles, check_closest, runner, uv_sphere, watertight_t,
};

use crate::{KdMode, KdSettings};

/// Every build: exact, approximate (few samples, so the sampled path runs on small soups),
/// lazy of both, without clipping, and with tiny parallel and lazy thresholds.
pub fn all_settings() -> Vec<KdSettings> {
    let approx = KdSettings {
        mode: KdMode::Approximate { samples: 4 },
        exact_below: 6,
        ..KdSettings::exact()
    };
    let mut par = KdSettings::exact();
    par.parallel_threshold = 2;
    let lazy_small = KdSettings {
        lazy_below: 8,
        ..KdSettings::exact().with_lazy(true)
    };
    vec![
        KdSettings::exact(),
        approx,
        KdSettings::approximate(),
        KdSettings::exact().with_lazy(true),
        lazy_small,
        KdSettings {
            lazy_below: 8,
            ..approx.with_lazy(true)
        },
        KdSettings {
            clip: false,
            ..KdSettings::exact()
        },
        KdSettings {
            clip: false,
            ..approx
        },
        par,
    ]
}
