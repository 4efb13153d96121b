//! What the bridge cannot trace, named by the mesh asset it comes from.

/// A Bevy mesh the bridge cannot turn into triangles (it is then not traced, and the app
/// gets a warning in `Diagnostics`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BridgeError {
    /// No `POSITION` attribute.
    #[error("mesh {mesh}: no vertex positions")]
    NoPositions {
        /// The mesh asset.
        mesh: String,
    },
    /// Positions not as three f32s.
    #[error("mesh {mesh}: positions are {format}, not Float32x3")]
    Positions {
        /// The mesh asset.
        mesh: String,
        /// Their format.
        format: String,
    },
    /// Lines or points.
    #[error("mesh {mesh}: topology {topology} has no triangles")]
    Topology {
        /// The mesh asset.
        mesh: String,
        /// Its primitive topology.
        topology: String,
    },
    /// An index past the vertices.
    #[error("mesh {mesh}: index {index} past its {vertices} vertices")]
    Index {
        /// The mesh asset.
        mesh: String,
        /// The index.
        index: usize,
        /// Vertices the mesh has.
        vertices: usize,
    },
    /// The mesh's data went to the GPU (`RenderAssetUsages::RENDER_WORLD` only).
    #[error(
        "mesh {mesh}: its data is not kept in the main world (RenderAssetUsages::MAIN_WORLD is off)"
    )]
    Extracted {
        /// The mesh asset.
        mesh: String,
    },
}
