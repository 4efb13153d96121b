//! The grid's build and traversal settings.

/// How a [`crate::Grid`] is built and walked.
///
/// `density` was swept on the protocol scenes (see [`GridSettings::DEFAULT_DENSITY`] and
/// `examples/grid_measure.rs`, which takes λ as an argument).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSettings {
    /// Cells per triangle, the λ of the density heuristic: the grid has about
    /// `density * triangles` cells, as cubic as the bounds allow. Default
    /// [`GridSettings::DEFAULT_DENSITY`].
    pub density: f32,
    /// Upper bound on the number of cells (a huge `density` or a huge soup stays within memory).
    /// Default `1 << 26`.
    pub max_cells: usize,
    /// Test a triangle listed in several cells once per ray (single rays) or once per packet
    /// (coherent grid traversal). Default on; off only to count what it saves.
    pub mailbox: bool,
    /// Cull each triangle against the planes bounding the packet (per 16-ray chunk) before
    /// testing it. Default on; off only to count what it saves.
    pub frustum_cull: bool,
    /// Single rays cross blocks of 4 x 4 x 4 cells that hold no triangle in one step
    /// (macrocells); packets are not affected.
    pub macrocells: bool,
    /// Soups of at least this many triangles are built in parallel (rayon). Default 4096.
    pub parallel_threshold: usize,
}

impl GridSettings {
    /// The default λ: 2 cells per triangle.
    ///
    /// PERF: frame times at λ 1 / 2 / 4 are flat within the machine's noise (the packets'
    /// cost is their set-up; their cells and tests trade against each other), λ 1 only
    /// builds faster; kept at 2 (measured in ac50a05).
    pub const DEFAULT_DENSITY: f32 = 2.0;

    /// The defaults: λ = [`GridSettings::DEFAULT_DENSITY`], mailboxing, culling and
    /// macrocells on.
    pub const fn new() -> Self {
        Self {
            density: Self::DEFAULT_DENSITY,
            max_cells: 1 << 26,
            mailbox: true,
            frustum_cull: true,
            macrocells: true,
            parallel_threshold: 4096,
        }
    }

    /// These settings with λ = `density`.
    #[must_use]
    pub const fn with_density(mut self, density: f32) -> Self {
        self.density = density;
        self
    }

    /// These settings with mailboxing switched.
    #[must_use]
    pub const fn with_mailbox(mut self, on: bool) -> Self {
        self.mailbox = on;
        self
    }

    /// These settings with frustum culling switched.
    #[must_use]
    pub const fn with_frustum_cull(mut self, on: bool) -> Self {
        self.frustum_cull = on;
        self
    }

    /// These settings with macrocells switched.
    #[must_use]
    pub const fn with_macrocells(mut self, on: bool) -> Self {
        self.macrocells = on;
        self
    }
}

impl Default for GridSettings {
    fn default() -> Self {
        Self::new()
    }
}
