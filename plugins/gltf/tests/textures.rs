//! Materials' textures, samplers, texture transforms, emission and alpha modes, and meshes'
//! texture coordinates and vertex colours, from small glTFs written here
//! (`common_textures`) and from `assets/fox.glb` and `assets/CesiumMan.glb`.

mod common;
mod common_textures;

use std::f32::consts::FRAC_PI_2;
use std::sync::Arc;

use common::asset;
use common_textures::{Doc, FLOAT, UBYTE, USHORT, data_uri, encode, floats, shorts};
use glam::{Vec2, Vec3, Vec4};
use image::{DynamicImage, ImageBuffer, ImageFormat, Rgb, Rgba};
use kinetrace_engine::material::{Filter, Sampler, Wrap};
use kinetrace_engine::{AlphaMode, TextureRef, TraceMaterial};
use kinetrace_gltf::{GltfScene, load};
use serde_json::json;

/// sRGB 128 as linear light.
const SRGB_128: f32 = 0.215_860_5;

/// A 2 x 2 RGBA image: top row (128, 0, 255, 128) and (255, 255, 255, 255), bottom row
/// black and transparent black.
fn test_image() -> DynamicImage {
    let mut image = ImageBuffer::new(2, 2);
    image.put_pixel(0, 0, Rgba([128u8, 0, 255, 128]));
    image.put_pixel(1, 0, Rgba([255, 255, 255, 255]));
    image.put_pixel(0, 1, Rgba([0, 0, 0, 255]));
    image.put_pixel(1, 1, Rgba([0, 0, 0, 0]));
    DynamicImage::ImageRgba8(image)
}

fn png() -> Vec<u8> {
    encode(&test_image(), ImageFormat::Png)
}

fn material(scene: &GltfScene) -> &TraceMaterial {
    &scene.meshes[0][0].material
}

fn base_texture(scene: &GltfScene) -> &TextureRef {
    material(scene)
        .base_color_texture
        .as_ref()
        .unwrap_or_else(|| panic!("no base colour texture; warnings {:?}", scene.warnings))
}

/// The test image, decoded: exact linear values, row 0 at the top.
fn assert_test_texels(texture: &TextureRef) {
    let t = &texture.texture;
    assert_eq!((t.width, t.height), (2, 2));
    assert_eq!(
        t.to_linear(),
        vec![
            Vec4::new(SRGB_128, 0.0, 1.0, 128.0 / 255.0),
            Vec4::ONE,
            Vec4::new(0.0, 0.0, 0.0, 1.0),
            Vec4::ZERO,
        ]
    );
}

#[test]
fn png_in_a_buffer_view() {
    let mut doc = Doc::quad();
    let image = doc.image_in_view(&png(), "image/png");
    let texture = doc.texture(image, None);
    let material = doc.textured(texture);
    doc.material_of(0, material);
    let scene = doc.load();
    let texture = base_texture(&scene);
    assert_test_texels(texture);
    assert_eq!(texture.texture.name, "image 0");
    assert_eq!(texture.tex_coord, 0);
    assert_eq!(
        texture.sampler,
        Sampler::default(),
        "no sampler: repeat, linear"
    );
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
}

#[test]
fn png_as_a_data_uri() {
    let mut doc = Doc::quad();
    let uri = data_uri("image/png", &png());
    let image = doc.push("images", json!({ "uri": uri, "name": "inline" }));
    let texture = doc.texture(image, None);
    let material = doc.textured(texture);
    doc.material_of(0, material);
    let scene = doc.load();
    assert_test_texels(base_texture(&scene));
    assert_eq!(base_texture(&scene).texture.name, "inline");
}

#[test]
fn png_in_a_file_beside_the_gltf() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("maps")).unwrap();
    std::fs::write(dir.path().join("maps/brick wall.png"), png()).unwrap();
    let mut doc = Doc::quad();
    let image = doc.push("images", json!({ "uri": "maps/brick%20wall.png" }));
    let texture = doc.texture(image, None);
    let material = doc.textured(texture);
    doc.material_of(0, material);
    let scene = doc.load_in(dir.path());
    assert_test_texels(base_texture(&scene));
    assert_eq!(base_texture(&scene).texture.name, "maps/brick%20wall.png");
}

#[test]
fn jpeg_in_a_buffer_view() {
    let grey = DynamicImage::ImageRgb8(ImageBuffer::from_pixel(16, 8, Rgb([128u8, 128, 128])));
    let mut doc = Doc::quad();
    let image = doc.image_in_view(&encode(&grey, ImageFormat::Jpeg), "image/jpeg");
    let texture = doc.texture(image, None);
    let material = doc.textured(texture);
    doc.material_of(0, material);
    let scene = doc.load();
    let t = &base_texture(&scene).texture;
    assert_eq!((t.width, t.height), (16, 8));
    for texel in &t.to_linear() {
        // JPEG is lossy: within a code value of 128 (linear 0.2122..0.2195).
        assert!((texel.x - SRGB_128).abs() < 0.004, "{texel}");
        assert_eq!(texel.w, 1.0);
    }
}

#[test]
fn texture_coordinates_float_and_normalized() {
    let mut doc = Doc::quad();
    let uv = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.25, 0.5];
    let set0 = doc.accessor(&floats(&uv), FLOAT, false, 4, "VEC2");
    let set1 = doc.accessor(&[0, 255, 51, 102, 255, 0, 128, 128], UBYTE, true, 4, "VEC2");
    let set2 = doc.accessor(
        &shorts(&[0, 65535, 13107, 0, 65535, 65535, 0, 0]),
        USHORT,
        true,
        4,
        "VEC2",
    );
    doc.attribute(0, "TEXCOORD_0", set0);
    doc.attribute(0, "TEXCOORD_1", set1);
    doc.attribute(0, "TEXCOORD_2", set2);
    let scene = doc.load();
    let sets = &scene.meshes[0][0].mesh.tex_coords;
    assert_eq!(sets.len(), 3, "{:?}", scene.warnings);
    let v = Vec2::new;
    assert_eq!(
        sets[0],
        [v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.25, 0.5)]
    );
    let b = 128.0 / 255.0;
    assert_eq!(sets[1], [v(0.0, 1.0), v(0.2, 0.4), v(1.0, 0.0), v(b, b)]);
    assert_eq!(
        sets[2],
        [v(0.0, 1.0), v(0.2, 0.0), v(1.0, 1.0), v(0.0, 0.0)]
    );
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
}

#[test]
fn texture_coordinates_that_do_not_fit_are_dropped_with_a_warning() {
    let mut doc = Doc::quad();
    let set0 = doc.accessor(&floats(&[0.5; 8]), FLOAT, false, 4, "VEC2");
    let short = doc.accessor(&floats(&[0.5; 6]), FLOAT, false, 3, "VEC2");
    let unnormalized = doc.accessor(&[1; 8], UBYTE, false, 4, "VEC2");
    let mut nan = [0.5; 8];
    nan[3] = f32::NAN;
    let nan = doc.accessor(&floats(&nan), FLOAT, false, 4, "VEC2");
    for (bad, problem) in [
        (short, "3 texture coordinates for 4 vertices"),
        (unnormalized, "not normalized"),
        (nan, "not finite"),
    ] {
        let mut doc = Doc {
            root: doc.root.clone(),
            bin: doc.bin.clone(),
        };
        doc.attribute(0, "TEXCOORD_0", set0);
        doc.attribute(0, "TEXCOORD_1", bad);
        doc.attribute(0, "TEXCOORD_2", set0);
        let scene = doc.load();
        assert_eq!(scene.meshes[0][0].mesh.tex_coords.len(), 1, "{problem}");
        let [w1, w2] = &scene.warnings[..] else {
            panic!("{:?}", scene.warnings)
        };
        for (w, set) in [(w1, 1), (w2, 2)] {
            assert!(
                w.contains("textures.gltf") && w.contains("mesh 0 primitive 0"),
                "{w}"
            );
            assert!(w.contains(&format!("TEXCOORD_{set} ignored")), "{w}");
        }
        assert!(w1.contains(problem), "{w1}");
        assert!(w2.contains("TEXCOORD_1 is missing or dropped"), "{w2}");
    }
}

#[test]
fn vertex_colours_vec3_bytes_and_vec4_floats() {
    let mut doc = Doc::quad();
    let rgb = [255u8, 0, 0, 0, 255, 0, 0, 0, 255, 51, 128, 255];
    let rgb = doc.accessor(&rgb, UBYTE, true, 4, "VEC3");
    doc.attribute(0, "COLOR_0", rgb);
    let scene = doc.load();
    let b = 128.0 / 255.0;
    assert_eq!(
        scene.meshes[0][0].mesh.colors.as_deref(),
        Some(
            &[
                Vec4::new(1.0, 0.0, 0.0, 1.0),
                Vec4::new(0.0, 1.0, 0.0, 1.0),
                Vec4::new(0.0, 0.0, 1.0, 1.0),
                Vec4::new(0.2, b, 1.0, 1.0)
            ][..]
        )
    );
    let rgba = [
        0.5, 0.25, 1.0, 0.75, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.2, 0.3, 0.4,
    ];
    let rgba = doc.accessor(&floats(&rgba), FLOAT, false, 4, "VEC4");
    doc.attribute(0, "COLOR_0", rgba);
    let scene = doc.load();
    let colors = scene.meshes[0][0].mesh.colors.as_ref().unwrap();
    assert_eq!(colors[0], Vec4::new(0.5, 0.25, 1.0, 0.75));
    assert_eq!(colors[3], Vec4::new(0.1, 0.2, 0.3, 0.4));
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
}

#[test]
fn vertex_colours_that_do_not_fit_are_dropped_with_a_warning() {
    let mut doc = Doc::quad();
    let short = doc.accessor(&floats(&[1.0; 9]), FLOAT, false, 3, "VEC3");
    doc.attribute(0, "COLOR_0", short);
    let scene = doc.load();
    assert_eq!(scene.meshes[0][0].mesh.colors, None);
    let [w] = &scene.warnings[..] else {
        panic!("{:?}", scene.warnings)
    };
    assert!(
        w.contains("textures.gltf: mesh 0 primitive 0 COLOR_0 ignored"),
        "{w}"
    );
    assert!(w.contains("3 colours for 4 vertices"), "{w}");
    let scalar = doc.accessor(&floats(&[1.0; 4]), FLOAT, false, 4, "SCALAR");
    doc.attribute(0, "COLOR_0", scalar);
    let scene = doc.load();
    assert_eq!(scene.meshes[0][0].mesh.colors, None);
    assert!(
        scene.warnings[0].contains("expected Vec4"),
        "{:?}",
        scene.warnings
    );
}

#[test]
fn sampler_enums_map_to_wrap_modes_and_filters() {
    let mut doc = Doc::quad();
    let image = doc.image_in_view(&png(), "image/png");
    let samplers = [
        json!({ "wrapS": 33071, "wrapT": 33648, "magFilter": 9728, "minFilter": 9987 }),
        json!({ "wrapS": 33648, "wrapT": 10497, "magFilter": 9729, "minFilter": 9984 }),
        json!({ "minFilter": 9986 }),
        json!({ "minFilter": 9985 }),
        json!({}),
    ];
    for (k, s) in samplers.into_iter().enumerate() {
        let sampler = doc.push("samplers", s);
        let texture = doc.texture(image, Some(sampler));
        let primitive = if k == 0 { 0 } else { doc.copy_primitive() };
        let material = doc.textured(texture);
        doc.material_of(primitive, material);
    }
    let scene = doc.load();
    let got: Vec<Sampler> = scene.meshes[0]
        .iter()
        .map(|p| p.material.base_color_texture.as_ref().unwrap().sampler)
        .collect();
    let s = |wrap_u, wrap_v, mag, min| Sampler {
        wrap_u,
        wrap_v,
        mag,
        min,
    };
    use Filter::{Linear, Nearest};
    use Wrap::{ClampToEdge, MirroredRepeat, Repeat};
    assert_eq!(
        got,
        [
            s(ClampToEdge, MirroredRepeat, Nearest, Linear),
            s(MirroredRepeat, Repeat, Linear, Nearest),
            s(Repeat, Repeat, Linear, Nearest),
            s(Repeat, Repeat, Linear, Linear),
            s(Repeat, Repeat, Linear, Linear),
        ]
    );
}

#[test]
fn texture_transform_of_the_extension_example() {
    let mut doc = Doc::quad();
    let uv = doc.accessor(&floats(&[0.0; 8]), FLOAT, false, 4, "VEC2");
    doc.attribute(0, "TEXCOORD_0", uv);
    doc.attribute(0, "TEXCOORD_1", uv);
    let image = doc.image_in_view(&png(), "image/png");
    let texture = doc.texture(image, None);
    doc.root["extensionsUsed"] = json!(["KHR_texture_transform"]);
    let transform = json!({ "offset": [0.0, 1.0], "rotation": FRAC_PI_2, "scale": [0.5, 0.5] });
    doc.push(
        "materials",
        json!({ "pbrMetallicRoughness": { "baseColorTexture": {
            "index": texture, "texCoord": 0,
            "extensions": { "KHR_texture_transform": transform } } } }),
    );
    let mut with_override = transform.clone();
    with_override["texCoord"] = json!(1);
    doc.push(
        "materials",
        json!({ "emissiveFactor": [1.0, 1.0, 1.0], "emissiveTexture": {
            "index": texture, "extensions": { "KHR_texture_transform": with_override } } }),
    );
    doc.material_of(0, 0);
    let second = doc.copy_primitive();
    doc.material_of(second, 1);
    let scene = doc.load();
    let base = base_texture(&scene);
    assert_eq!(base.tex_coord, 0);
    // The lower-left quadrant of the image: (1, 0) to (0, 0.5), (0, 1) to (0.5, 1).
    let m = base.transform;
    assert!(
        m.transform_point2(Vec2::new(1.0, 0.0))
            .abs_diff_eq(Vec2::new(0.0, 0.5), 1e-6)
    );
    assert!(
        m.transform_point2(Vec2::new(0.0, 1.0))
            .abs_diff_eq(Vec2::new(0.5, 1.0), 1e-6)
    );
    assert!(
        m.transform_point2(Vec2::ZERO)
            .abs_diff_eq(Vec2::new(0.0, 1.0), 1e-6)
    );
    let emissive = scene.meshes[0][1]
        .material
        .emissive_texture
        .as_ref()
        .unwrap();
    assert_eq!(emissive.tex_coord, 1, "the extension's texCoord overrides");
    assert_eq!(emissive.transform, m);
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
}

#[test]
fn alpha_modes() {
    let mut doc = Doc::quad();
    let modes = [
        json!({ "alphaMode": "MASK", "alphaCutoff": 0.3, "name": "leaves" }),
        json!({ "alphaMode": "MASK" }),
        json!({ "alphaMode": "BLEND", "name": "glass" }),
        json!({ "alphaMode": "OPAQUE", "alphaCutoff": 0.9 }),
    ];
    for (k, mode) in modes.into_iter().enumerate() {
        let material = doc.push("materials", mode);
        let primitive = if k == 0 { 0 } else { doc.copy_primitive() };
        doc.material_of(primitive, material);
    }
    let scene = doc.load();
    let got: Vec<AlphaMode> = scene.meshes[0].iter().map(|p| p.material.alpha).collect();
    assert_eq!(
        got,
        [
            AlphaMode::Mask { cutoff: 0.3 },
            AlphaMode::Mask { cutoff: 0.5 },
            AlphaMode::Mask { cutoff: 0.5 },
            AlphaMode::Opaque,
        ]
    );
    let [w] = &scene.warnings[..] else {
        panic!("{:?}", scene.warnings)
    };
    assert!(
        w.ends_with("textures.gltf: material 2 \"glass\": alphaMode BLEND is drawn as MASK at 0.5"),
        "{w}"
    );
    let summary = scene.summary();
    assert_eq!(
        summary.masked_materials,
        [
            ("leaves".to_owned(), 0.3),
            ("material 1".to_owned(), 0.5),
            ("glass".to_owned(), 0.5)
        ]
    );
    let text = summary.to_string();
    assert!(
        text.contains("alpha masks:   3\n    \"leaves\", cutoff 0.300"),
        "{text}"
    );
}

#[test]
fn emission_factor_strength_and_texture() {
    let mut doc = Doc::quad();
    let image = doc.image_in_view(&png(), "image/png");
    let texture = doc.texture(image, None);
    doc.root["extensionsUsed"] = json!(["KHR_materials_emissive_strength"]);
    doc.push(
        "materials",
        json!({ "emissiveFactor": [1.0, 0.5, 0.25], "emissiveTexture": { "index": texture },
                "extensions": { "KHR_materials_emissive_strength": { "emissiveStrength": 4.0 } } }),
    );
    doc.material_of(0, 0);
    let second = doc.copy_primitive();
    let plain = doc.push("materials", json!({ "emissiveFactor": [0.0, 0.5, 1.0] }));
    doc.material_of(second, plain);
    let scene = doc.load();
    let lit = material(&scene);
    assert_eq!(lit.emissive, Vec3::new(4.0, 2.0, 1.0));
    assert!(lit.base_color_texture.is_none());
    assert_test_texels(lit.emissive_texture.as_ref().unwrap());
    let plain = &scene.meshes[0][1].material;
    assert_eq!(plain.emissive, Vec3::new(0.0, 0.5, 1.0));
    assert!(plain.emissive_texture.is_none());
}

/// One material per broken image, on primitives 0, 1, ...: each falls back to its factor.
fn assert_fallbacks(doc: &mut Doc, images: &[serde_json::Value], expected: &[&[&str]]) {
    for (k, image) in images.iter().enumerate() {
        let image = doc.push("images", image.clone());
        let texture = doc.texture(image, None);
        let material = doc.push(
            "materials",
            json!({ "pbrMetallicRoughness": { "baseColorFactor": [0.5, 0.5, 0.5, 1.0],
                    "baseColorTexture": { "index": texture } } }),
        );
        let primitive = if k == 0 { 0 } else { doc.copy_primitive() };
        doc.material_of(primitive, material);
    }
    let scene = doc.load();
    for primitive in &scene.meshes[0] {
        assert_eq!(
            primitive.material,
            TraceMaterial::color(Vec4::new(0.5, 0.5, 0.5, 1.0))
        );
    }
    assert_eq!(scene.warnings.len(), expected.len(), "{:?}", scene.warnings);
    for (warning, parts) in scene.warnings.iter().zip(expected) {
        assert!(warning.contains("textures.gltf: image "), "{warning}");
        assert!(warning.ends_with("the materials that use it fall back to their factors"));
        for part in *parts {
            assert!(warning.contains(part), "{part:?} in {warning}");
        }
    }
}

#[test]
fn missing_corrupt_and_foreign_images_fall_back_to_the_factor() {
    let mut doc = Doc::quad();
    let mut corrupt = png();
    corrupt.truncate(60);
    corrupt.extend_from_slice(&[0xAB; 40]);
    let corrupt = doc.view(&corrupt);
    let gif = data_uri("image/gif", b"GIF89a\x01\x00\x01\x00\x00\x00\x00;");
    let images = [
        json!({ "uri": "nowhere.png", "name": "lost" }),
        json!({ "bufferView": corrupt, "mimeType": "image/png" }),
        json!({ "uri": gif }),
        json!({ "uri": "http://example.com/a.png" }),
        json!({ "uri": "data:image/png;base64,@@@@" }),
    ];
    let expected: [&[&str]; 5] = [
        &["image 0 \"lost\" (nowhere.png)", "nowhere.png not found"],
        &["image 1:", "decode error"],
        &["image 2:", "is Gif, not PNG or JPEG"],
        &[
            "image 3 (http://example.com/a.png)",
            "only data URIs and paths relative",
        ],
        &["image 4:", "bad data URI"],
    ];
    assert_fallbacks(&mut doc, &images, &expected);
}

#[test]
fn materials_sharing_an_image_share_one_texture() {
    let mut doc = Doc::quad();
    let image = doc.image_in_view(&png(), "image/png");
    let repeat = doc.texture(image, None);
    let clamp_sampler = doc.push("samplers", json!({ "wrapS": 33071, "wrapT": 33071 }));
    let clamp = doc.texture(image, Some(clamp_sampler));
    let material = doc.textured(repeat);
    doc.material_of(0, material);
    let second = doc.copy_primitive();
    let other = doc.push(
        "materials",
        json!({ "pbrMetallicRoughness": { "baseColorTexture": { "index": clamp } },
                "emissiveTexture": { "index": repeat } }),
    );
    doc.material_of(second, other);
    let third = doc.copy_primitive();
    doc.material_of(third, 0);
    let scene = doc.load();
    let [a, b, c] = &scene.meshes[0][..] else {
        panic!()
    };
    let first = &a.material.base_color_texture.as_ref().unwrap().texture;
    let textures = [
        &b.material.base_color_texture.as_ref().unwrap().texture,
        &b.material.emissive_texture.as_ref().unwrap().texture,
        &c.material.base_color_texture.as_ref().unwrap().texture,
    ];
    for t in textures {
        assert!(Arc::ptr_eq(first, t));
    }
    assert_eq!(scene.summary().textures, [("image 0".to_owned(), 2, 2)]);
}

#[test]
fn only_images_that_used_materials_use_are_decoded() {
    let mut doc = Doc::quad();
    doc.push("images", json!({ "uri": "unused-by-any-texture.png" }));
    let lost = doc.push("images", json!({ "uri": "unused-material.png" }));
    let texture = doc.texture(lost, None);
    doc.push(
        "materials",
        json!({ "pbrMetallicRoughness": { "baseColorTexture": { "index": texture } } }),
    );
    let scene = doc.load();
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    assert!(scene.summary().to_string().contains("textures:      none"));
}

#[test]
fn a_texture_on_a_missing_coordinate_set_is_kept_with_a_warning() {
    let mut doc = Doc::quad();
    let image = doc.image_in_view(&png(), "image/png");
    let texture = doc.texture(image, None);
    let info = json!({ "index": texture, "texCoord": 1 });
    doc.push(
        "materials",
        json!({ "name": "decal", "pbrMetallicRoughness": { "baseColorTexture": info } }),
    );
    doc.material_of(0, 0);
    let scene = doc.load();
    assert_eq!(base_texture(&scene).tex_coord, 1);
    let [w] = &scene.warnings[..] else {
        panic!("{:?}", scene.warnings)
    };
    assert!(
        w.ends_with(
            "textures.gltf: mesh 0 primitive 0: material 0 \"decal\" baseColorTexture \
             reads TEXCOORD_1, which the primitive lacks; it is drawn without the texture"
        ),
        "{w}"
    );
}

#[test]
fn the_fox_has_its_png_texture_and_coordinates() {
    let scene = load(&asset("fox.glb")).unwrap();
    let fox = &scene.meshes[0][0];
    assert_eq!(fox.material_name, "fox_material");
    let texture = fox.material.base_color_texture.as_ref().unwrap();
    assert_eq!(
        (texture.texture.width, texture.texture.height),
        (1024, 1024)
    );
    assert_eq!(texture.tex_coord, 0);
    assert_eq!(texture.sampler.min, Filter::Linear, "LINEAR_MIPMAP_LINEAR");
    assert_eq!(fox.mesh.tex_coords.len(), 1);
    assert_eq!(fox.mesh.tex_coords[0].len(), fox.mesh.positions.len());
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    let text = scene.summary().to_string();
    assert!(
        text.contains("textures:      1\n    \"image 0\", 1024 x 1024"),
        "{text}"
    );
}

#[test]
fn cesium_man_has_its_jpeg_texture() {
    let scene = load(&asset("CesiumMan.glb")).unwrap_or_else(|e| panic!("{e}"));
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    let man = &scene.meshes[0][0];
    assert_eq!(man.mesh.indices.len(), 4672);
    let texture = man.material.base_color_texture.as_ref().unwrap();
    assert_eq!(
        (texture.texture.width, texture.texture.height),
        (1024, 1024)
    );
    assert_eq!(man.mesh.tex_coords[0].len(), man.mesh.positions.len());
    // A JPEG has no alpha; its colours are not all black.
    assert!(texture.texture.to_linear().iter().all(|t| t.w == 1.0));
    assert!(texture.texture.to_linear().iter().any(|t| t.x > 0.1));
    let s = scene.summary();
    assert_eq!(
        (s.skins, s.clips.len()),
        (0, 0),
        "this copy has no skin or clip"
    );
    assert!(s.camera.is_none() && s.lights.is_empty());
}

/// `BYTE` (signed) accessor components.
const BYTE: u32 = 5120;

#[test]
fn morph_targets_texture_coordinate_deltas_are_read() {
    let mut doc = Doc::quad();
    let shift = doc.accessor(&floats(&[0.25, 0.0].repeat(4)), FLOAT, false, 4, "VEC2");
    let signed: Vec<u8> = [127i8, -127, 0, 64, -128, 0, 0, 0]
        .iter()
        .map(|&b| b as u8)
        .collect();
    let snorm = doc.accessor(&signed, BYTE, true, 4, "VEC2");
    doc.root["meshes"][0]["primitives"][0]["targets"] = json!([
        { "TEXCOORD_0": shift },
        { "TEXCOORD_0": snorm, "TEXCOORD_1": shift }
    ]);
    let dir = tempfile::tempdir().unwrap();
    let from_json = doc.load_in(dir.path());
    let from_glb = load(&doc.write_glb(dir.path())).unwrap_or_else(|e| panic!("{e}"));
    for scene in [&from_json, &from_glb] {
        let targets = &scene.meshes[0][0].targets;
        assert_eq!(targets.len(), 2);
        assert_eq!(
            targets[0].tex_coords,
            vec![Some(vec![Vec2::new(0.25, 0.0); 4])]
        );
        assert_eq!(
            targets[1].tex_coords,
            vec![Some(vec![
                Vec2::new(1.0, -1.0),
                Vec2::new(0.0, 64.0 / 127.0),
                Vec2::new(-1.0, 0.0),
                Vec2::ZERO,
            ])],
            "normalised signed bytes, -128 clamped to -1"
        );
        // The quad has no TEXCOORD_1: that delta is left out, with a warning.
        assert!(
            scene
                .warnings
                .iter()
                .any(|w| w.contains("target 1 TEXCOORD_1") && w.contains("no TEXCOORD_1")),
            "{:?}",
            scene.warnings
        );
    }
}

#[test]
fn a_morph_targets_texture_coordinates_at_a_missing_accessor_are_an_error() {
    let mut doc = Doc::quad();
    doc.root["meshes"][0]["primitives"][0]["targets"] = json!([{ "TEXCOORD_0": 99 }]);
    let dir = tempfile::tempdir().unwrap();
    let path = doc.write(dir.path());
    let error = load(&path).unwrap_err().to_string();
    for part in [
        "textures.gltf",
        "accessor 99",
        "target 0 TEXCOORD_0",
        "does not exist",
    ] {
        assert!(error.contains(part), "{part:?} not in {error}");
    }
    // A delta list of the wrong length names the target too.
    let mut doc = Doc::quad();
    let short = doc.accessor(&floats(&[0.0; 4]), FLOAT, false, 2, "VEC2");
    doc.root["meshes"][0]["primitives"][0]["targets"] = json!([{ "TEXCOORD_0": short }]);
    let error = load(&doc.write(dir.path())).unwrap_err().to_string();
    assert!(
        error.contains("target 0") && error.contains("TEXCOORD"),
        "{error}"
    );
}
