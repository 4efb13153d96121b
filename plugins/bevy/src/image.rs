//! The traced frame out: the shaded [`Framebuffer`] copied each frame into an `Image` asset
//! (sRGB RGBA8) that the game can show on a sprite or a UI node, or save.

use bevy_asset::{Assets, Handle, RenderAssetUsages};
use bevy_ecs::prelude::*;
use bevy_image::Image;
use kinetrace_engine::Framebuffer;
use wgpu_types::{Extent3d, TextureDimension, TextureFormat};

/// The `Image` asset that holds the traced frame, made at startup; its size follows the
/// render settings.
#[derive(Resource, Debug, Clone)]
pub struct TracedImage(pub Handle<Image>);

pub(crate) fn make_traced_image(mut commands: Commands, images: Option<ResMut<Assets<Image>>>) {
    if let Some(mut images) = images {
        let handle = images.add(image_of(&Framebuffer::default()));
        commands.insert_resource(TracedImage(handle));
    }
}

/// Copies the frame into the [`TracedImage`] when the shade stage changed it.
pub(crate) fn write_traced_image(
    frame: Res<Framebuffer>,
    target: Option<Res<TracedImage>>,
    images: Option<ResMut<Assets<Image>>>,
) {
    let (Some(target), Some(mut images)) = (target, images) else {
        return;
    };
    if !frame.is_changed() {
        return;
    }
    let Some(mut image) = images.get_mut(&target.0) else {
        return;
    };
    let same_size = image.width() == frame.width && image.height() == frame.height;
    match (&mut image.data, same_size) {
        (Some(data), true) => data.copy_from_slice(frame_bytes(&frame)),
        _ => *image = image_of(&frame),
    }
}

/// An sRGB RGBA8 image of `frame` (1 x 1 transparent when it is empty).
pub fn image_of(frame: &Framebuffer) -> Image {
    let (w, h, data) = if frame.width == 0 || frame.height == 0 {
        (1, 1, vec![0; 4])
    } else {
        (frame.width, frame.height, frame_bytes(frame).to_vec())
    };
    Image::new(
        Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        data,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::default(),
    )
}

fn frame_bytes(frame: &Framebuffer) -> &[u8] {
    frame.pixels.as_flattened()
}
