//! Malformed input is an error, never a panic: real files truncated at many lengths and with
//! bytes flipped (seeded), and the hand-made glTFs' JSON mangled. What still loads is
//! spawned and animated for two frames, so that posing never panics on it either.

mod common;

use common::{app_with, asset, handmade, skinned};
use kinetrace_engine::FrameClock;
use kinetrace_gltf::load;
use serde_json::Value;

/// The hand-made files: JSON (buffer at `handmade.bin`) and buffer.
fn handmade_files() -> [(Value, Vec<u8>); 2] {
    [
        (handmade::json("handmade.bin"), handmade::bin()),
        (skinned::json("handmade.bin"), skinned::bin()),
    ]
}

/// A small xorshift generator, seeded, so that failures reproduce.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// `default` rounds, or `KINETRACE_FUZZ_ROUNDS` for a longer hunt.
fn rounds(default: usize) -> usize {
    std::env::var("KINETRACE_FUZZ_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(default)
}

/// Loads `bytes` written as `name`; any result but a panic is fine, and errors name the file.
fn load_bytes(dir: &std::path::Path, name: &str, bytes: &[u8]) {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    match load(&path) {
        Err(e) => assert!(e.to_string().contains(name), "{e}"),
        Ok(scene) => {
            let (mut app, _) = app_with(&scene);
            for frame in [0, 5] {
                app.world_mut().resource_mut::<FrameClock>().frame = frame;
                app.update();
            }
        }
    }
}

/// Where the JSON chunk of a GLB ends (mangling there reaches the parser, not just data).
fn json_end(glb: &[u8]) -> usize {
    20 + u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize
}

#[test]
fn truncated_glbs_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["fox.glb", "toys.glb"] {
        let whole = std::fs::read(asset(name)).unwrap();
        let end = json_end(&whole);
        let mut cuts = vec![
            0,
            3,
            4,
            11,
            12,
            16,
            19,
            20,
            21,
            end / 2,
            end - 1,
            end,
            end + 7,
        ];
        cuts.extend([whole.len() / 2, whole.len() - 4, whole.len() - 1]);
        for cut in cuts {
            load_bytes(dir.path(), &format!("cut-{cut}-{name}"), &whole[..cut]);
            assert!(
                load(&dir.path().join(format!("cut-{cut}-{name}"))).is_err(),
                "{name} cut at {cut}"
            );
        }
    }
}

#[test]
fn flipped_bytes_are_errors_or_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for name in ["fox.glb", "SimpleSkin.gltf", "features.glb"] {
        let whole = std::fs::read(asset(name)).unwrap();
        let header = if name.ends_with(".glb") {
            json_end(&whole)
        } else {
            whole.len()
        };
        for round in 0..rounds(150) {
            let mut bytes = whole.clone();
            for _ in 0..1 + rng.below(4) {
                // Mostly in the header and JSON, where the structure is.
                let at = if rng.below(4) == 0 {
                    rng.below(bytes.len())
                } else {
                    rng.below(header)
                };
                bytes[at] ^= 1 << rng.below(8);
            }
            load_bytes(dir.path(), &format!("flip-{round}-{name}"), &bytes);
        }
    }
}

#[test]
fn mangled_json_values_are_errors_or_scenes() {
    for (file, (json, bin)) in handmade_files().into_iter().enumerate() {
        mangle_numbers(file, &json, &bin);
    }
}

fn mangle_numbers(file: usize, json: &Value, bin: &[u8]) {
    let dir = tempfile::tempdir().unwrap();
    let text = serde_json::to_string(json).unwrap();
    // Replace numbers one at a time with values that break counts, offsets and indices.
    let numbers: Vec<usize> = text
        .match_indices(|c: char| c.is_ascii_digit())
        .map(|(i, _)| i)
        .filter(|&i| !text.as_bytes()[i - 1].is_ascii_digit() && text.as_bytes()[i - 1] != b'.')
        .collect();
    let replacements = [
        "0",
        "1",
        "3",
        "7",
        "255",
        "4294967295",
        "18446744073709551615",
        "-1",
        "1e40",
    ];
    let mut rng = Rng(42);
    for round in 0..rounds(300) {
        let at = numbers[rng.below(numbers.len())];
        let len = text[at..]
            .find(|c: char| !c.is_ascii_digit() && c != '.')
            .unwrap_or(0);
        let mangled = format!(
            "{}{}{}",
            &text[..at],
            replacements[rng.below(replacements.len())],
            &text[at + len..]
        );
        let sub = dir.path().join(format!("r{file}-{round}"));
        std::fs::create_dir(&sub).unwrap();
        std::fs::write(sub.join("handmade.bin"), bin).unwrap();
        load_bytes(&sub, "handmade.gltf", mangled.as_bytes());
    }
}

#[test]
fn not_gltf_and_missing_files_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("notes.glb");
    std::fs::write(&plain, "this is not a glTF file\n").unwrap();
    assert!(matches!(
        load(&plain),
        Err(kinetrace_gltf::GltfError::NotGltf { .. })
    ));
    let empty = dir.path().join("empty.gltf");
    std::fs::write(&empty, "").unwrap();
    assert!(matches!(
        load(&empty),
        Err(kinetrace_gltf::GltfError::NotGltf { .. })
    ));
    let missing = dir.path().join("nowhere.glb");
    let err = load(&missing).unwrap_err();
    assert!(matches!(err, kinetrace_gltf::GltfError::Io { .. }));
    assert!(err.to_string().contains("nowhere.glb"), "{err}");
    let small = dir.path().join("small.glb");
    std::fs::write(&small, b"glTF\x02\0\0\0\x05\0\0\0").unwrap();
    assert!(matches!(
        load(&small),
        Err(kinetrace_gltf::GltfError::Parse { .. })
    ));
}

/// Every JSON pointer in `value`.
fn pointers(value: &serde_json::Value, at: String, out: &mut Vec<String>) {
    match value {
        serde_json::Value::Object(map) => {
            for (k, v) in map {
                pointers(v, format!("{at}/{k}"), out);
            }
        }
        serde_json::Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                pointers(v, format!("{at}/{i}"), out);
            }
        }
        _ => {}
    }
    out.push(at);
}

#[test]
fn replaced_json_members_are_errors_or_scenes() {
    for (file, (json, bin)) in handmade_files().into_iter().enumerate() {
        replace_members(file, &json, &bin);
    }
}

fn replace_members(file: usize, good: &Value, bin: &[u8]) {
    use serde_json::json;
    let dir = tempfile::tempdir().unwrap();
    let mut all = Vec::new();
    pointers(good, String::new(), &mut all);
    all.retain(|p| !p.is_empty());
    let values = [
        json!(null),
        json!(0),
        json!(-1),
        json!(2),
        json!(1e40),
        json!(4294967296u64),
        json!("x"),
        json!("STEP"),
        json!("VEC4"),
        json!([]),
        json!({}),
        json!(true),
        json!([0, 0]),
        json!([0, 1, 2, 3]),
    ];
    let mut rng = Rng(7);
    for round in 0..rounds(300) {
        let mut json = good.clone();
        for _ in 0..1 + rng.below(2) {
            let at = &all[rng.below(all.len())];
            if let Some(slot) = json.pointer_mut(at) {
                *slot = values[rng.below(values.len())].clone();
            }
        }
        let sub = dir.path().join(format!("m{file}-{round}"));
        std::fs::create_dir(&sub).unwrap();
        std::fs::write(sub.join("handmade.bin"), bin).unwrap();
        load_bytes(&sub, "handmade.gltf", &serde_json::to_vec(&json).unwrap());
    }
}
