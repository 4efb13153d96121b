//! `kinetrace render --out`: the extension chooses the format. The real binary renders the
//! animated fox at 64x64 and what it wrote is read back: GIF and APNG animations with one
//! frame per rendered frame, `.png` without `{frame}` over several frames as an APNG, an
//! OpenEXR of float pixels; an unknown extension fails naming the file and writes nothing.

mod common;

use common::{files_in, text};

use std::io::BufReader;
use std::path::Path;
use std::process::{Command, Output};

use image::AnimationDecoder;
use image::codecs::gif::GifDecoder;
use image::codecs::png::PngDecoder;

const FOX: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/fox.glb");

/// Renders the fox's frames `frames` at 64x64 to `out`.
fn render(out: &Path, frames: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kinetrace"))
        .args(["render", FOX, "--size", "64", "--frames", frames, "--out"])
        .arg(out)
        .output()
        .expect("run kinetrace")
}

fn render_ok(out: &Path, frames: &str) {
    let o = render(out, frames);
    assert!(o.status.success(), "render {}: {}", out.display(), text(&o));
}

/// The frames of the APNG at `path` (failing if it is not an APNG), RGBA8.
fn apng_frames(path: &Path) -> Vec<image::Frame> {
    let file = BufReader::new(std::fs::File::open(path).unwrap());
    let decoder = PngDecoder::new(file).unwrap();
    assert!(decoder.is_apng().unwrap(), "{} is an APNG", path.display());
    decoder
        .apng()
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap()
}

/// True when the frames are not all the same picture (the fox moves).
fn moves(frames: &[image::Frame]) -> bool {
    frames
        .windows(2)
        .any(|w| w[0].buffer().as_raw() != w[1].buffer().as_raw())
}

#[test]
fn gif_holds_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fox.gif");
    render_ok(&out, "0..3");
    assert_eq!(files_in(dir.path()), ["fox.gif"]);
    let file = BufReader::new(std::fs::File::open(&out).unwrap());
    let frames = GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(frames.len(), 3);
    assert_eq!(frames[0].buffer().dimensions(), (64, 64));
    // 1/30 s, in the GIF's hundredths of a second.
    assert_eq!(frames[0].delay().numer_denom_ms(), (30, 1));
    assert!(moves(&frames), "the frames differ");
}

#[test]
fn apng_holds_every_frame_and_matches_the_numbered_pngs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fox.apng");
    render_ok(&out, "0..3");
    let frames = apng_frames(&out);
    assert_eq!(frames.len(), 3);
    let (num, den) = frames[0].delay().numer_denom_ms();
    assert!((f64::from(num) / f64::from(den) - 1000.0 / 30.0).abs() < 1e-9);
    assert!(moves(&frames), "the frames differ");

    // The same frames as numbered PNGs, pixel for pixel.
    let numbered = dir.path().join("fox_{frame}.png");
    render_ok(&numbered, "0..3");
    assert_eq!(
        files_in(dir.path()),
        ["fox.apng", "fox_0000.png", "fox_0001.png", "fox_0002.png"]
    );
    for (f, frame) in frames.iter().enumerate() {
        let png = image::open(dir.path().join(format!("fox_000{f}.png"))).unwrap();
        assert_eq!(
            png.to_rgba8().as_raw(),
            frame.buffer().as_raw(),
            "frame {f}"
        );
    }
}

#[test]
fn png_without_frame_number_over_several_frames_is_an_apng() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fox.png");
    render_ok(&out, "0..3");
    assert_eq!(files_in(dir.path()), ["fox.png"], "no _NNNN files any more");
    assert_eq!(apng_frames(&out).len(), 3);

    // One frame: a plain PNG.
    let still = dir.path().join("still.png");
    render_ok(&still, "1..2");
    let file = BufReader::new(std::fs::File::open(&still).unwrap());
    assert!(!PngDecoder::new(file).unwrap().is_apng().unwrap());
}

#[test]
fn exr_of_one_frame_opens_as_float() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fox.exr");
    render_ok(&out, "0..1");
    let img = image::open(&out).unwrap();
    assert!(
        matches!(
            img.color(),
            image::ColorType::Rgb32F | image::ColorType::Rgba32F
        ),
        "{:?}",
        img.color()
    );
    assert_eq!((img.width(), img.height()), (64, 64));
    let px = img.to_rgb32f();
    let lit = px.pixels().filter(|p| p.0.iter().any(|&c| c > 0.0)).count();
    assert!(
        lit > 64 * 64 / 2,
        "linear colours were written: {lit} lit pixels"
    );
    assert!(
        px.pixels().all(|p| p.0.iter().all(|c| c.is_finite())),
        "finite"
    );
}

#[test]
fn several_float_frames_need_a_frame_number() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fox.hdr");
    let o = render(&out, "0..3");
    let msg = text(&o);
    assert!(!o.status.success(), "must fail: {msg}");
    assert!(msg.contains("fox.hdr") && msg.contains("{frame}"), "{msg}");
    assert!(files_in(dir.path()).is_empty(), "nothing written");
    render_ok(&dir.path().join("fox_{frame}.hdr"), "0..2");
    assert_eq!(files_in(dir.path()), ["fox_0000.hdr", "fox_0001.hdr"]);
}

#[test]
fn an_unknown_extension_fails_naming_the_file_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fox.jpg");
    let o = render(&out, "0..3");
    let msg = text(&o);
    assert!(!o.status.success(), "must fail: {msg}");
    assert!(!msg.contains("panicked"), "no panic: {msg}");
    assert!(msg.contains("fox.jpg"), "names the file: {msg}");
    assert!(
        msg.contains(".png") && msg.contains(".gif") && msg.contains(".exr"),
        "lists the formats: {msg}"
    );
    assert!(
        !msg.contains("update_ms"),
        "fails before rendering (no table): {msg}"
    );
    assert!(files_in(dir.path()).is_empty(), "nothing written");
}
