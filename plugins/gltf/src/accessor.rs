//! Checked accessor reads. Before the gltf crate's readers run, each accessor is checked for
//! the element type its use allows, a non-zero count, a stride no smaller than one element,
//! and byte ranges inside its buffer view and buffer (with overflow-free arithmetic), because
//! the readers' own arithmetic and `unreachable!`s assume a valid file.

use std::path::Path;

use glam::{Mat4, Quat, Vec2, Vec3, Vec4};
use gltf::accessor::{self, Accessor, DataType, Dimensions, Item};
use gltf::animation::util::{MorphTargetWeights, Rotations};
use gltf::buffer;
use gltf::mesh::util::ReadJoints;

use crate::GltfError;

/// Reads accessors of one document against its loaded buffers.
#[derive(Clone, Copy)]
pub(crate) struct Reader<'s> {
    pub path: &'s Path,
    pub buffers: &'s [buffer::Data],
}

impl<'s> Reader<'s> {
    /// `VEC3` floats (positions, normals, translations, scales).
    pub fn vec3(&self, accessor: Accessor<'_>, used_as: &str) -> Result<Vec<Vec3>, GltfError> {
        self.check(&accessor, used_as, Dimensions::Vec3, &[DataType::F32])?;
        let items = self.items::<[f32; 3]>(&accessor, used_as)?;
        Ok(items.map(Vec3::from).collect())
    }

    /// `SCALAR` unsigned integers of 8, 16 or 32 bits (vertex indices).
    pub fn indices(&self, accessor: Accessor<'_>, used_as: &str) -> Result<Vec<u32>, GltfError> {
        let types = [DataType::U8, DataType::U16, DataType::U32];
        self.check(&accessor, used_as, Dimensions::Scalar, &types)?;
        Ok(match accessor.data_type() {
            DataType::U8 => self
                .items::<u8>(&accessor, used_as)?
                .map(u32::from)
                .collect(),
            DataType::U16 => self
                .items::<u16>(&accessor, used_as)?
                .map(u32::from)
                .collect(),
            _ => self.items::<u32>(&accessor, used_as)?.collect(),
        })
    }

    /// `SCALAR` floats (key times).
    pub fn floats(&self, accessor: Accessor<'_>, used_as: &str) -> Result<Vec<f32>, GltfError> {
        self.check(&accessor, used_as, Dimensions::Scalar, &[DataType::F32])?;
        Ok(self.items::<f32>(&accessor, used_as)?.collect())
    }

    /// `VEC4` rotations, float or normalised integers, as (not renormalised) quaternions.
    pub fn rotations(&self, accessor: Accessor<'_>, used_as: &str) -> Result<Vec<Quat>, GltfError> {
        self.check(&accessor, used_as, Dimensions::Vec4, &NORMALIZED_OR_FLOAT)?;
        let a = &accessor;
        let rotations = match accessor.data_type() {
            DataType::I8 => Rotations::I8(self.items(a, used_as)?),
            DataType::U8 => Rotations::U8(self.items(a, used_as)?),
            DataType::I16 => Rotations::I16(self.items(a, used_as)?),
            DataType::U16 => Rotations::U16(self.items(a, used_as)?),
            _ => Rotations::F32(self.items(a, used_as)?),
        };
        Ok(rotations.into_f32().map(Quat::from_array).collect())
    }

    /// `SCALAR` morph weights, float or normalised integers.
    pub fn weights(&self, accessor: Accessor<'_>, used_as: &str) -> Result<Vec<f32>, GltfError> {
        self.check(&accessor, used_as, Dimensions::Scalar, &NORMALIZED_OR_FLOAT)?;
        let a = &accessor;
        let weights = match accessor.data_type() {
            DataType::I8 => MorphTargetWeights::I8(self.items(a, used_as)?),
            DataType::U8 => MorphTargetWeights::U8(self.items(a, used_as)?),
            DataType::I16 => MorphTargetWeights::I16(self.items(a, used_as)?),
            DataType::U16 => MorphTargetWeights::U16(self.items(a, used_as)?),
            _ => MorphTargetWeights::F32(self.items(a, used_as)?),
        };
        Ok(weights.into_f32().collect())
    }

    /// `VEC4` joint indices of 8 or 16 bits (`JOINTS_n`).
    pub fn joints(
        &self,
        accessor: Accessor<'_>,
        used_as: &str,
    ) -> Result<Vec<[u16; 4]>, GltfError> {
        self.check(
            &accessor,
            used_as,
            Dimensions::Vec4,
            &[DataType::U8, DataType::U16],
        )?;
        let joints = match accessor.data_type() {
            DataType::U8 => ReadJoints::U8(self.items(&accessor, used_as)?),
            _ => ReadJoints::U16(self.items(&accessor, used_as)?),
        };
        Ok(joints.into_u16().collect())
    }

    /// `VEC4` skin weights (`WEIGHTS_n`): floats, or normalised unsigned bytes or shorts
    /// (glTF 2.0 §3.11: `c / 255`, `c / 65535`, correctly rounded, as the reference harness
    /// decodes them; the gltf crate's own reader multiplies by a rounded reciprocal).
    pub fn skin_weights(
        &self,
        accessor: Accessor<'_>,
        used_as: &str,
    ) -> Result<Vec<[f32; 4]>, GltfError> {
        let types = [DataType::F32, DataType::U8, DataType::U16];
        self.check(&accessor, used_as, Dimensions::Vec4, &types)?;
        let a = &accessor;
        Ok(match accessor.data_type() {
            DataType::U8 => self
                .items::<[u8; 4]>(a, used_as)?
                .map(|w| w.map(|c| f32::from(c) / 255.0))
                .collect(),
            DataType::U16 => self
                .items::<[u16; 4]>(a, used_as)?
                .map(|w| w.map(|c| f32::from(c) / 65535.0))
                .collect(),
            _ => self.items::<[f32; 4]>(a, used_as)?.collect(),
        })
    }

    /// `VEC2` texture coordinates (`TEXCOORD_n`): floats, or normalised unsigned bytes or
    /// shorts (glTF 2.0 §3.7.2.1: `c / 255`, `c / 65535`).
    pub fn tex_coords(
        &self,
        accessor: Accessor<'_>,
        used_as: &str,
    ) -> Result<Vec<Vec2>, GltfError> {
        self.check(&accessor, used_as, Dimensions::Vec2, &FLOAT_OR_UNORM)?;
        self.check_normalized(&accessor, used_as)?;
        let a = &accessor;
        Ok(match accessor.data_type() {
            DataType::U8 => self
                .items::<[u8; 2]>(a, used_as)?
                .map(|c| Vec2::from(c.map(unorm8)))
                .collect(),
            DataType::U16 => self
                .items::<[u16; 2]>(a, used_as)?
                .map(|c| Vec2::from(c.map(unorm16)))
                .collect(),
            _ => self
                .items::<[f32; 2]>(a, used_as)?
                .map(Vec2::from)
                .collect(),
        })
    }

    /// `VEC2` texture coordinate displacements (a morph target's `TEXCOORD_n`): floats, or
    /// normalised signed or unsigned bytes or shorts (glTF 2.0 §3.7.2.2; signed as
    /// `max(c / 127, -1)` and `max(c / 32767, -1)`).
    pub fn tex_coord_deltas(
        &self,
        accessor: Accessor<'_>,
        used_as: &str,
    ) -> Result<Vec<Vec2>, GltfError> {
        self.check(&accessor, used_as, Dimensions::Vec2, &NORMALIZED_OR_FLOAT)?;
        self.check_normalized(&accessor, used_as)?;
        let a = &accessor;
        Ok(match accessor.data_type() {
            DataType::I8 => self
                .items::<[i8; 2]>(a, used_as)?
                .map(|c| Vec2::from(c.map(|c| (f32::from(c) / 127.0).max(-1.0))))
                .collect(),
            DataType::I16 => self
                .items::<[i16; 2]>(a, used_as)?
                .map(|c| Vec2::from(c.map(|c| (f32::from(c) / 32767.0).max(-1.0))))
                .collect(),
            _ => self.tex_coords(accessor, used_as)?,
        })
    }

    /// `VEC3` or `VEC4` vertex colours (`COLOR_n`): floats, or normalised unsigned bytes or
    /// shorts, as RGBA (a `VEC3` colour gets alpha 1).
    pub fn colors(&self, accessor: Accessor<'_>, used_as: &str) -> Result<Vec<Vec4>, GltfError> {
        let dimensions = match accessor.dimensions() {
            Dimensions::Vec3 => Dimensions::Vec3,
            _ => Dimensions::Vec4,
        };
        self.check(&accessor, used_as, dimensions, &FLOAT_OR_UNORM)?;
        self.check_normalized(&accessor, used_as)?;
        let a = &accessor;
        let rgb = |c: [f32; 3]| Vec3::from(c).extend(1.0);
        Ok(match (dimensions, accessor.data_type()) {
            (Dimensions::Vec3, DataType::U8) => self
                .items::<[u8; 3]>(a, used_as)?
                .map(|c| rgb(c.map(unorm8)))
                .collect(),
            (Dimensions::Vec3, DataType::U16) => self
                .items::<[u16; 3]>(a, used_as)?
                .map(|c| rgb(c.map(unorm16)))
                .collect(),
            (Dimensions::Vec3, _) => self.items::<[f32; 3]>(a, used_as)?.map(rgb).collect(),
            (_, DataType::U8) => self
                .items::<[u8; 4]>(a, used_as)?
                .map(|c| Vec4::from(c.map(unorm8)))
                .collect(),
            (_, DataType::U16) => self
                .items::<[u16; 4]>(a, used_as)?
                .map(|c| Vec4::from(c.map(unorm16)))
                .collect(),
            _ => self
                .items::<[f32; 4]>(a, used_as)?
                .map(Vec4::from)
                .collect(),
        })
    }

    /// `MAT4` floats, column-major (inverse bind matrices).
    pub fn mat4(&self, accessor: Accessor<'_>, used_as: &str) -> Result<Vec<Mat4>, GltfError> {
        self.check(&accessor, used_as, Dimensions::Mat4, &[DataType::F32])?;
        let items = self.items::<[[f32; 4]; 4]>(&accessor, used_as)?;
        Ok(items.map(|m| Mat4::from_cols_array_2d(&m)).collect())
    }

    /// The gltf crate's iterator over a checked accessor.
    fn items<T: Item>(
        &self,
        accessor: &Accessor<'_>,
        used_as: &str,
    ) -> Result<accessor::Iter<'s, T>, GltfError> {
        let buffers = self.buffers;
        accessor::Iter::new(accessor.clone(), move |b: buffer::Buffer<'_>| {
            buffers.get(b.index()).map(|data| data.0.as_slice())
        })
        .ok_or_else(|| self.fail(accessor, used_as, "has no data".to_owned()))
    }

    fn check(
        &self,
        accessor: &Accessor<'_>,
        used_as: &str,
        dimensions: Dimensions,
        types: &[DataType],
    ) -> Result<(), GltfError> {
        let fail = |problem: String| self.fail(accessor, used_as, problem);
        let (found_dims, found_type) = (accessor.dimensions(), accessor.data_type());
        if found_dims != dimensions || !types.contains(&found_type) {
            return Err(fail(format!(
                "is {found_dims:?} of {found_type:?}, expected {dimensions:?} of {types:?}"
            )));
        }
        let count = accessor.count();
        if count == 0 {
            return Err(fail("has count 0".to_owned()));
        }
        let size = accessor.size();
        match accessor.view() {
            Some(view) => self
                .check_range(&view, accessor.offset(), size, count)
                .map_err(fail)?,
            // All zeros but the sparse values: nothing bounds the count but this.
            None if count > MAX_VIEWLESS_COUNT => {
                return Err(fail(format!(
                    "has count {count} without a buffer view (at most {MAX_VIEWLESS_COUNT})"
                )));
            }
            None => {}
        }
        if let Some(sparse) = accessor.sparse() {
            let n = sparse.count();
            if n == 0 || n > count {
                return Err(fail(format!("has {n} sparse values for {count} elements")));
            }
            let indices = sparse.indices();
            let index_size = indices.index_type().size();
            self.check_range(&indices.view(), indices.offset(), index_size, n)
                .map_err(fail)?;
            let values = sparse.values();
            self.check_range(&values.view(), values.offset(), size, n)
                .map_err(fail)?;
        }
        Ok(())
    }

    /// Integer components of texture coordinates and colours must be normalised (glTF 2.0
    /// §3.7.2.1).
    fn check_normalized(&self, accessor: &Accessor<'_>, used_as: &str) -> Result<(), GltfError> {
        if accessor.data_type() == DataType::F32 || accessor.normalized() {
            return Ok(());
        }
        Err(self.fail(
            accessor,
            used_as,
            format!("is {:?} but not normalized", accessor.data_type()),
        ))
    }

    /// `count` elements of `size` bytes from `offset` in `view` lie inside the view, and the
    /// view inside its buffer.
    fn check_range(
        &self,
        view: &buffer::View<'_>,
        offset: usize,
        size: usize,
        count: usize,
    ) -> Result<(), String> {
        let stride = view.stride().unwrap_or(size);
        if stride < size {
            return Err(format!(
                "buffer view {} has byteStride {stride} < element size {size}",
                view.index()
            ));
        }
        let end = stride
            .checked_mul(count - 1)
            .and_then(|n| n.checked_add(offset))
            .and_then(|n| n.checked_add(size));
        if end.is_none_or(|end| end > view.length()) {
            return Err(format!(
                "reads past the end of buffer view {}",
                view.index()
            ));
        }
        let buffer = view.buffer().index();
        let view_end = view.offset().checked_add(view.length());
        let buffer_len = self.buffers.get(buffer).map_or(0, |data| data.len());
        if view_end.is_none_or(|end| end > buffer_len) {
            return Err(format!(
                "buffer view {} reads past the end of buffer {buffer}",
                view.index()
            ));
        }
        Ok(())
    }

    fn fail(&self, accessor: &Accessor<'_>, used_as: &str, problem: String) -> GltfError {
        GltfError::Accessor {
            path: self.path.to_owned(),
            accessor: accessor.index(),
            used_as: used_as.to_owned(),
            problem,
        }
    }
}

/// Largest element count of an accessor without a buffer view (sparse values on zeros),
/// whose memory no file size bounds.
const MAX_VIEWLESS_COUNT: usize = 1 << 26;

/// What glTF allows for rotation and weights outputs.
const NORMALIZED_OR_FLOAT: [DataType; 5] = [
    DataType::F32,
    DataType::I8,
    DataType::U8,
    DataType::I16,
    DataType::U16,
];

/// What glTF allows for texture coordinates and vertex colours.
const FLOAT_OR_UNORM: [DataType; 3] = [DataType::F32, DataType::U8, DataType::U16];

/// A normalised unsigned byte as a float: `c / 255`, correctly rounded.
fn unorm8(c: u8) -> f32 {
    f32::from(c) / 255.0
}

/// A normalised unsigned short as a float: `c / 65535`, correctly rounded.
fn unorm16(c: u16) -> f32 {
    f32::from(c) / 65535.0
}
