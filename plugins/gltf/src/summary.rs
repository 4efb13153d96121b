//! What `kinetrace info` prints about a scene: counts of meshes, primitives and triangles
//! (unique and as drawn), instances, textures, masked materials, clips, skins, morph targets,
//! the camera and the light.

use std::collections::BTreeSet;
use std::fmt;
use std::sync::Arc;

use kinetrace_animation::ClipInfo;
use kinetrace_engine::{Aabb, AlphaMode, LightKind, TraceLight};

use crate::GltfScene;

/// Counts and facts about a loaded scene. `Display` writes a readable multi-line report.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSummary {
    /// The file name.
    pub file: String,
    /// glTF meshes in the file.
    pub meshes: usize,
    /// Primitives over all meshes of the file.
    pub primitives: usize,
    /// Triangles of the distinct meshes the scene draws, each counted once.
    pub unique_triangles: usize,
    /// Triangles as drawn: every instance counted.
    pub drawn_triangles: usize,
    /// Scene nodes that draw a mesh.
    pub instances: usize,
    /// The distinct textures the file's primitives use (base colour and emissive), in first
    /// use: name, width and height in texels.
    pub textures: Vec<(String, u32, u32)>,
    /// The masked materials the file's primitives use (`BLEND` included, drawn as masks), in
    /// first use: name and cutoff.
    pub masked_materials: Vec<(String, f32)>,
    /// The animations.
    pub clips: Vec<ClipInfo>,
    /// Skins in the file (posed each frame by linear blend skinning).
    pub skins: usize,
    /// Morph targets over all primitives of the file (blended each frame).
    pub morph_targets: usize,
    /// The camera used: its node's name and vertical field of view, or `None` when a default
    /// camera is made.
    pub camera: Option<(String, f32)>,
    /// The lights, depth-first: each node's name and its light; none means a headlight is
    /// made.
    pub lights: Vec<(String, TraceLight)>,
    /// World box at rest.
    pub bounds: Aabb,
}

impl GltfScene {
    /// Counts of what the file holds and the scene draws.
    pub fn summary(&self) -> SceneSummary {
        let order = self.depth_first();
        let triangles =
            |mesh: usize| -> usize { self.meshes[mesh].iter().map(|p| p.mesh.indices.len()).sum() };
        let drawn: Vec<usize> = order
            .iter()
            .filter_map(|&(n, _)| self.nodes[n].mesh)
            .collect();
        let distinct: BTreeSet<usize> = drawn.iter().copied().collect();
        let named = |n: usize| self.nodes[n].name.clone();
        SceneSummary {
            file: self.file_name(),
            meshes: self.meshes.len(),
            primitives: self.meshes.iter().map(Vec::len).sum(),
            unique_triangles: distinct.iter().map(|&m| triangles(m)).sum(),
            drawn_triangles: drawn.iter().map(|&m| triangles(m)).sum(),
            instances: drawn.len(),
            textures: self.textures(),
            masked_materials: self.masked_materials(),
            clips: self.clips.clone(),
            skins: self.skins.len(),
            morph_targets: self
                .meshes
                .iter()
                .flatten()
                .map(|p| p.morph_targets())
                .sum(),
            camera: self
                .camera_node()
                .and_then(|n| Some((named(n), self.nodes[n].camera?))),
            lights: self
                .light_nodes()
                .into_iter()
                .filter_map(|n| Some((named(n), self.nodes[n].light?)))
                .collect(),
            bounds: self.bounds,
        }
    }
}

impl GltfScene {
    fn textures(&self) -> Vec<(String, u32, u32)> {
        let mut seen = BTreeSet::new();
        self.meshes
            .iter()
            .flatten()
            .flat_map(|p| [&p.material.base_color_texture, &p.material.emissive_texture])
            .flatten()
            .filter(|t| seen.insert(Arc::as_ptr(&t.texture)))
            .map(|t| (t.texture.name.clone(), t.texture.width, t.texture.height))
            .collect()
    }

    fn masked_materials(&self) -> Vec<(String, f32)> {
        let mut seen = BTreeSet::new();
        self.meshes
            .iter()
            .flatten()
            .filter_map(|p| match p.material.alpha {
                AlphaMode::Mask { cutoff } => Some((p.material_name.clone(), cutoff)),
                AlphaMode::Opaque => None,
            })
            .filter(|(name, _)| seen.insert(name.clone()))
            .collect()
    }
}

impl fmt::Display for SceneSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{}", self.file)?;
        let plural = if self.primitives == 1 { "" } else { "s" };
        writeln!(
            f,
            "  meshes:        {} ({} primitive{plural})",
            self.meshes, self.primitives
        )?;
        writeln!(f, "  instances:     {}", self.instances)?;
        writeln!(
            f,
            "  triangles:     {} unique, {} drawn",
            thousands(self.unique_triangles),
            thousands(self.drawn_triangles)
        )?;
        self.fmt_materials(f)?;
        self.fmt_clips(f)?;
        let skinning = if self.skins > 0 {
            " (posed each frame: linear blend skinning)"
        } else {
            ""
        };
        writeln!(f, "  skins:         {}{skinning}", self.skins)?;
        let blended = if self.morph_targets > 0 {
            " (blended each frame)"
        } else {
            ""
        };
        writeln!(f, "  morph targets: {}{blended}", self.morph_targets)?;
        match &self.camera {
            Some((node, yfov)) => {
                writeln!(f, "  camera:        node {node:?}, yfov {yfov:.3} rad")?
            }
            None => writeln!(
                f,
                "  camera:        none (a default camera frames the scene)"
            )?,
        }
        if self.lights.is_empty() {
            writeln!(f, "  lights:        none (a headlight follows the camera)")?;
        }
        for (k, (node, light)) in self.lights.iter().enumerate() {
            let head = if k == 0 {
                "  lights:       "
            } else {
                "                "
            };
            let (what, unit) = match light.kind {
                LightKind::Point => ("point light".to_owned(), "cd"),
                LightKind::Spot {
                    inner_cone,
                    outer_cone,
                } => (
                    format!(
                        "spot light ({:.1}°..{:.1}°)",
                        inner_cone.to_degrees(),
                        outer_cone.to_degrees()
                    ),
                    "cd",
                ),
                LightKind::Directional => ("directional light".to_owned(), "lux"),
            };
            let range = light
                .range
                .map_or(String::new(), |r| format!(", range {r:.3}"));
            writeln!(
                f,
                "{head} {what} at node {node:?}, {:.1} {unit}{range}",
                light.intensity
            )?;
        }
        if self.bounds.is_empty() {
            write!(f, "  bounds:        empty")
        } else {
            let (min, max) = (self.bounds.min, self.bounds.max);
            write!(
                f,
                "  bounds:        ({:.3}, {:.3}, {:.3}) .. ({:.3}, {:.3}, {:.3}), diagonal {:.3}",
                min.x,
                min.y,
                min.z,
                max.x,
                max.y,
                max.z,
                self.bounds.diagonal()
            )
        }
    }
}

impl SceneSummary {
    fn fmt_materials(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.textures.is_empty() {
            writeln!(f, "  textures:      none")?;
        } else {
            writeln!(f, "  textures:      {}", self.textures.len())?;
        }
        for (name, width, height) in &self.textures {
            writeln!(f, "    {name:?}, {width} x {height}")?;
        }
        if self.masked_materials.is_empty() {
            return writeln!(f, "  alpha masks:   none");
        }
        writeln!(f, "  alpha masks:   {}", self.masked_materials.len())?;
        for (name, cutoff) in &self.masked_materials {
            writeln!(f, "    {name:?}, cutoff {cutoff:.3}")?;
        }
        Ok(())
    }

    fn fmt_clips(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.clips.is_empty() {
            return writeln!(f, "  clips:         none");
        }
        writeln!(f, "  clips:         {}", self.clips.len())?;
        for (i, clip) in self.clips.iter().enumerate() {
            writeln!(f, "    {i}: {:?}, {:.3} s", clip.name, clip.duration)?;
        }
        Ok(())
    }
}

/// `1234567` as `1,234,567`.
fn thousands(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn thousands_separators() {
        assert_eq!(super::thousands(0), "0");
        assert_eq!(super::thousands(999), "999");
        assert_eq!(super::thousands(1000), "1,000");
        assert_eq!(super::thousands(1_388_864), "1,388,864");
    }
}
