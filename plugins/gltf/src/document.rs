//! From a file to a validated `gltf::Document` and its buffers, without a panic on any input.
//!
//! The gltf crate (1.4) panics on a few malformed inputs that its own checks let through: a
//! GLB header length below 12, a `POSITION` index past the accessors (read by its schema
//! validation before the index is checked), an animation channel target with a bad node or
//! path (its validation skips channel targets), and a relative buffer URI that
//! percent-decodes to invalid UTF-8. Those are checked here first. Only buffers are loaded
//! here; the images that materials use are read and decoded later (`image`).

use std::collections::HashMap;
use std::path::Path;

use gltf::json::validation::{Error as SchemaError, Validate};
use gltf::{Document, Semantic, buffer};

use crate::GltfError;

/// A parsed, schema-checked document with its buffer contents.
pub(crate) struct Source {
    pub document: Document,
    pub buffers: Vec<buffer::Data>,
    /// The morph targets' `TEXCOORD_n` accessors, which the gltf crate's JSON model drops.
    pub tex_coord_targets: TexCoordTargets,
}

/// Per mesh and primitive, per morph target, its `TEXCOORD_n` attributes as `(n, accessor
/// index)` (indices not checked yet).
#[derive(Debug, Default)]
pub(crate) struct TexCoordTargets(HashMap<(usize, usize), Vec<TargetTexCoords>>);

/// One morph target's `TEXCOORD_n` attributes as `(n, accessor index)`, by `n`.
type TargetTexCoords = Vec<(u32, usize)>;

impl TexCoordTargets {
    /// Read from the file's JSON (the GLB's JSON chunk or the whole `.gltf`); anything not
    /// shaped as glTF says is skipped (the schema check has already passed the rest).
    fn read(bytes: &[u8]) -> Self {
        let glb = gltf::Glb::from_slice(bytes).ok();
        let text = glb.as_ref().map_or(bytes, |g| &g.json);
        let mut out = HashMap::new();
        // A second parse of the JSON only for a file that has morph targets.
        if !text.windows(9).any(|w| w == b"\"targets\"") {
            return Self(out);
        }
        let Ok(json) = serde_json::from_slice::<serde_json::Value>(text) else {
            return Self(out);
        };
        let meshes = json.get("meshes").and_then(|m| m.as_array());
        for (m, mesh) in meshes.into_iter().flatten().enumerate() {
            let primitives = mesh.get("primitives").and_then(|p| p.as_array());
            for (p, primitive) in primitives.into_iter().flatten().enumerate() {
                let targets = primitive.get("targets").and_then(|t| t.as_array());
                let per_target: Vec<TargetTexCoords> = targets
                    .into_iter()
                    .flatten()
                    .map(|target| {
                        let attributes = target.as_object().into_iter().flatten();
                        let mut sets: Vec<(u32, usize)> = attributes
                            .filter_map(|(name, index)| {
                                let set = name.strip_prefix("TEXCOORD_")?.parse().ok()?;
                                Some((set, usize::try_from(index.as_u64()?).ok()?))
                            })
                            .collect();
                        sets.sort_unstable();
                        sets
                    })
                    .collect();
                if per_target.iter().any(|t| !t.is_empty()) {
                    out.insert((m, p), per_target);
                }
            }
        }
        Self(out)
    }

    /// Target `k`'s `TEXCOORD_n` accessors for primitive `p` of mesh `m`.
    pub fn of(&self, m: usize, p: usize, k: usize) -> &[(u32, usize)] {
        self.0
            .get(&(m, p))
            .and_then(|t| t.get(k))
            .map_or(&[], Vec::as_slice)
    }
}

/// Reads, parses and validates `path`, and loads its buffers.
pub(crate) fn open(path: &Path) -> Result<Source, GltfError> {
    let bytes = std::fs::read(path).map_err(|source| GltfError::Io {
        path: path.to_owned(),
        source,
    })?;
    check_container(path, &bytes)?;
    let gltf::Gltf { document, blob } =
        gltf::Gltf::from_slice_without_validation(&bytes).map_err(|source| GltfError::Parse {
            path: path.to_owned(),
            source,
        })?;
    let root = document.into_json();
    check_position_indices(path, &root)?;
    validate(path, &root)?;
    let document = Document::from_json_without_validation(root);
    check_buffer_uris(path, &document)?;
    let buffers = load_buffers(path, &document, blob)?;
    let tex_coord_targets = TexCoordTargets::read(&bytes);
    Ok(Source {
        document,
        buffers,
        tex_coord_targets,
    })
}

/// Each buffer's bytes: the GLB's BIN chunk, a data URI, or a file beside `path`.
fn load_buffers(
    path: &Path,
    document: &Document,
    mut blob: Option<Vec<u8>>,
) -> Result<Vec<buffer::Data>, GltfError> {
    let base = path.parent().unwrap_or(Path::new("."));
    let mut buffers = Vec::with_capacity(document.buffers().len());
    for buffer in document.buffers() {
        let fail = |problem: String| GltfError::Buffer {
            path: path.to_owned(),
            buffer: buffer.index(),
            problem,
        };
        let data = buffer::Data::from_source_and_blob(buffer.source(), Some(base), &mut blob)
            .map_err(|e| fail(e.to_string()))?;
        if data.len() < buffer.length() {
            return Err(fail(format!(
                "{} bytes, but byteLength is {}",
                data.len(),
                buffer.length()
            )));
        }
        buffers.push(data);
    }
    Ok(buffers)
}

/// A GLB must start with a 12-byte header whose length covers at least itself; anything else
/// must look like JSON.
fn check_container(path: &Path, bytes: &[u8]) -> Result<(), GltfError> {
    if let Some(header) = bytes.strip_prefix(b"glTF") {
        let length = header
            .get(4..8)
            .and_then(|b| b.try_into().ok())
            .map(u32::from_le_bytes);
        return match length {
            Some(length) if length >= 12 => Ok(()),
            _ => Err(GltfError::Parse {
                path: path.to_owned(),
                source: gltf::Error::Binary(gltf::binary::Error::Length {
                    length: length.unwrap_or(0),
                    length_read: bytes.len(),
                }),
            }),
        };
    }
    let first = bytes.iter().copied().find(|b| !b.is_ascii_whitespace());
    match first {
        Some(b'{') => Ok(()),
        _ => Err(GltfError::NotGltf {
            path: path.to_owned(),
        }),
    }
}

/// The gltf crate's schema hook indexes the accessors with `POSITION` before checking it.
fn check_position_indices(path: &Path, root: &gltf::json::Root) -> Result<(), GltfError> {
    let key = gltf::json::validation::Checked::Valid(Semantic::Positions);
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            if let Some(index) = primitive.attributes.get(&key)
                && index.value() >= root.accessors.len()
            {
                return Err(GltfError::Invalid {
                    path: path.to_owned(),
                    problems: format!(
                        "meshes[{m}].primitives[{p}].attributes.POSITION: index out of bounds"
                    ),
                });
            }
        }
    }
    Ok(())
}

/// The gltf crate's schema check, plus animation channel targets (which its `Animation`
/// validation skips, and its accessors then `unwrap`), less two rules kinetrace handles
/// itself: a missing `POSITION` becomes [`GltfError::MissingPositions`] with its mesh and
/// primitive, and a `POSITION` accessor without `min`/`max` is accepted (bounds are computed
/// from the data).
fn validate(path: &Path, root: &gltf::json::Root) -> Result<(), GltfError> {
    let mut problems = Vec::new();
    let mut report = |at: &dyn Fn() -> gltf::json::Path, error: SchemaError| {
        let at = at().to_string();
        let position = r#"attributes["POSITION"]"#;
        let tolerated = at.ends_with(position) && matches!(error, SchemaError::Missing)
            || at.ends_with(&format!("{position}.min"))
            || at.ends_with(&format!("{position}.max"));
        if !tolerated {
            problems.push(format!("{at}: {error}"));
        }
    };
    root.validate(root, gltf::json::Path::new, &mut report);
    for (a, animation) in root.animations.iter().enumerate() {
        for (c, channel) in animation.channels.iter().enumerate() {
            let at = || {
                gltf::json::Path::new()
                    .field("animations")
                    .index(a)
                    .field("channels")
                    .index(c)
                    .field("target")
            };
            channel.target.validate(root, at, &mut report);
        }
    }
    if problems.is_empty() {
        return Ok(());
    }
    let shown = problems.len().min(8);
    let mut text = problems[..shown].join("; ");
    if problems.len() > shown {
        text += &format!("; and {} more", problems.len() - shown);
    }
    Err(GltfError::Invalid {
        path: path.to_owned(),
        problems: text,
    })
}

/// A relative URI that percent-decodes to invalid UTF-8 makes the gltf crate panic.
fn check_buffer_uris(path: &Path, document: &Document) -> Result<(), GltfError> {
    for buffer in document.buffers() {
        if let buffer::Source::Uri(uri) = buffer.source()
            && !uri.contains(':')
            && !percent_decodes_to_utf8(uri)
        {
            return Err(GltfError::Buffer {
                path: path.to_owned(),
                buffer: buffer.index(),
                problem: format!("URI {uri:?} does not decode to UTF-8"),
            });
        }
    }
    Ok(())
}

fn percent_decodes_to_utf8(uri: &str) -> bool {
    percent_decode(uri).is_some()
}

/// `uri` with its `%XX` escapes decoded (a `%` not followed by two hex digits is kept), or
/// `None` when the result is not UTF-8.
pub(crate) fn percent_decode(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut decoded = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = bytes
            .get(i + 1..i + 3)
            .filter(|h| h.iter().all(u8::is_ascii_hexdigit))
            .and_then(|h| std::str::from_utf8(h).ok())
            .and_then(|h| u8::from_str_radix(h, 16).ok());
        match (bytes[i], hex) {
            (b'%', Some(byte)) => {
                decoded.push(byte);
                i += 3;
            }
            (byte, _) => {
                decoded.push(byte);
                i += 1;
            }
        }
    }
    String::from_utf8(decoded).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_decoding() {
        assert!(percent_decodes_to_utf8("a%20b.bin"));
        assert!(percent_decodes_to_utf8("100%.bin"));
        assert!(!percent_decodes_to_utf8("%FF.bin"));
        assert_eq!(
            percent_decode("my%20file.png").as_deref(),
            Some("my file.png")
        );
    }
}
