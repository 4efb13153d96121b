//! Bevy's meshes in: every entity with a `Mesh3d` gets a [`TraceMesh`] converted from its
//! `Assets<Mesh>` entry (positions, normals, indices), one `Arc` per asset, so that entities
//! sharing a handle share one object structure, and a modified asset (its `AssetEvent`) gives
//! its entities a new one, which rebuilds it. Moving such an entity changes only its
//! `GlobalTransform`: the top level is all that is rebuilt.

use std::collections::HashMap;
use std::sync::Arc;

use bevy_asset::{AssetEvent, AssetId, Assets};
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use bevy_mesh::{Indices, Mesh, Mesh3d, PrimitiveTopology, VertexAttributeValues};
use glam::Vec3;
use kinetrace_engine::{Diagnostics, TraceMesh, TriangleMesh};

use crate::BridgeError;

/// Marks a [`TraceMesh`] the bridge made from the entity's `Mesh3d` (so that it removes only
/// its own when the `Mesh3d` goes).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct FromMesh3d(pub AssetId<Mesh>);

/// What was converted from a mesh asset beside its traced mesh, by asset: a new traced mesh
/// means a new version of the asset, to convert again.
pub(crate) type ByVersion<T> = HashMap<AssetId<Mesh>, (Arc<TriangleMesh>, Option<Arc<T>>)>;

/// The converted meshes, by asset: each converted once while it is unchanged.
#[derive(Resource, Debug, Default)]
pub struct BridgedMeshes {
    meshes: HashMap<AssetId<Mesh>, Result<Arc<TriangleMesh>, BridgeError>>,
}

impl BridgedMeshes {
    /// The kinetrace mesh of asset `id`, converting it if needed; `None` while the asset is
    /// not loaded. A mesh that cannot be traced is reported once in [`Diagnostics`].
    fn get(
        &mut self,
        id: AssetId<Mesh>,
        assets: &Assets<Mesh>,
        diagnostics: &mut Diagnostics,
    ) -> Option<Arc<TriangleMesh>> {
        use std::collections::hash_map::Entry;
        let converted = match self.meshes.entry(id) {
            Entry::Occupied(e) => e.into_mut(),
            Entry::Vacant(v) => {
                let converted = triangle_mesh(&format!("{id}"), assets.get(id)?).map(Arc::new);
                if let Err(e) = &converted {
                    diagnostics.warnings.push(format!("not traced: {e}"));
                }
                v.insert(converted)
            }
        };
        converted.as_ref().ok().cloned()
    }
}

/// The triangles of a Bevy mesh (a triangle list or strip, indexed or not), named `name`.
pub fn triangle_mesh(name: &str, mesh: &Mesh) -> Result<TriangleMesh, BridgeError> {
    let what = || name.to_owned();
    let positions: Vec<Vec3> = match mesh.try_attribute_option(Mesh::ATTRIBUTE_POSITION) {
        Ok(Some(VertexAttributeValues::Float32x3(p))) => p.iter().map(|&p| Vec3::from(p)).collect(),
        Ok(Some(other)) => {
            return Err(BridgeError::Positions {
                mesh: what(),
                format: format!("{:?}", bevy_mesh::VertexFormat::from(other)),
            });
        }
        Ok(None) => return Err(BridgeError::NoPositions { mesh: what() }),
        Err(_) => return Err(BridgeError::Extracted { mesh: what() }),
    };
    let normals = match mesh.try_attribute_option(Mesh::ATTRIBUTE_NORMAL) {
        Ok(Some(VertexAttributeValues::Float32x3(n))) if n.len() == positions.len() => {
            Some(n.iter().map(|&n| Vec3::from(n)).collect())
        }
        _ => None,
    };
    let n = positions.len();
    // Texture coordinate sets in order, stopping at the first missing or unusable one.
    let mut tex_coords = Vec::new();
    for attribute in [Mesh::ATTRIBUTE_UV_0, Mesh::ATTRIBUTE_UV_1] {
        match mesh.try_attribute_option(attribute) {
            Ok(Some(VertexAttributeValues::Float32x2(t))) if t.len() == n => {
                tex_coords.push(t.iter().map(|&t| glam::Vec2::from(t)).collect());
            }
            _ => break,
        }
    }
    let colors = match mesh.try_attribute_option(Mesh::ATTRIBUTE_COLOR) {
        Ok(Some(VertexAttributeValues::Float32x4(c))) if c.len() == n => {
            Some(c.iter().map(|&c| glam::Vec4::from(c)).collect())
        }
        _ => None,
    };
    let order: Vec<usize> = match mesh.try_indices_option() {
        Ok(Some(Indices::U16(i))) => i.iter().map(|&i| usize::from(i)).collect(),
        Ok(Some(Indices::U32(i))) => i.iter().map(|&i| i as usize).collect(),
        Ok(None) => (0..positions.len()).collect(),
        Err(_) => return Err(BridgeError::Extracted { mesh: what() }),
    };
    if let Some(&bad) = order.iter().find(|&&i| i >= positions.len()) {
        return Err(BridgeError::Index {
            mesh: what(),
            index: bad,
            vertices: positions.len(),
        });
    }
    let corner = |i: usize| order[i] as u32;
    let indices: Vec<[u32; 3]> = match mesh.primitive_topology() {
        PrimitiveTopology::TriangleList => (0..order.len() / 3)
            .map(|t| [corner(3 * t), corner(3 * t + 1), corner(3 * t + 2)])
            .collect(),
        // Every other triangle of a strip is wound the other way round.
        PrimitiveTopology::TriangleStrip => (0..order.len().saturating_sub(2))
            .map(|t| {
                let (a, b, c) = (corner(t), corner(t + 1), corner(t + 2));
                if t % 2 == 0 { [a, b, c] } else { [b, a, c] }
            })
            .collect(),
        other => {
            return Err(BridgeError::Topology {
                mesh: what(),
                topology: format!("{other:?}"),
            });
        }
    };
    Ok(TriangleMesh {
        name: name.to_owned(),
        positions,
        normals,
        indices,
        tex_coords,
        colors,
    })
}

/// Entities whose `Mesh3d` is new or changed, or that have no traced mesh yet (an asset
/// still loading).
type NeedsMesh = Or<(Changed<Mesh3d>, Without<FromMesh3d>)>;

/// The `Mesh3d` entities [`sync_meshes`] looks at.
#[derive(SystemParam)]
pub(crate) struct Meshes3d<'w, 's> {
    needs: Query<'w, 's, (Entity, &'static Mesh3d), NeedsMesh>,
    all: Query<'w, 's, (Entity, &'static Mesh3d, &'static FromMesh3d)>,
    ours: Query<'w, 's, (), With<FromMesh3d>>,
    removed: RemovedComponents<'w, 's, Mesh3d>,
}

/// Keeps each `Mesh3d` entity's [`TraceMesh`] in step with its asset.
pub(crate) fn sync_meshes(
    mut commands: Commands,
    mut bridged: ResMut<BridgedMeshes>,
    mut diagnostics: ResMut<Diagnostics>,
    assets: Option<Res<Assets<Mesh>>>,
    mut events: MessageReader<AssetEvent<Mesh>>,
    q: Meshes3d,
) {
    let Meshes3d {
        needs,
        all,
        ours,
        mut removed,
    } = q;
    for e in removed.read() {
        if ours.contains(e)
            && let Ok(mut entity) = commands.get_entity(e)
        {
            entity.remove::<(TraceMesh, FromMesh3d)>();
        }
    }
    let Some(assets) = assets else {
        return;
    };
    let mut changed: Vec<AssetId<Mesh>> = Vec::new();
    for event in events.read() {
        if let AssetEvent::Modified { id } | AssetEvent::Removed { id } = *event {
            bridged.meshes.remove(&id);
            changed.push(id);
        }
    }
    let mut give =
        |entity: Entity, id: AssetId<Mesh>| match bridged.get(id, &assets, &mut diagnostics) {
            Some(mesh) => {
                commands
                    .entity(entity)
                    .insert((TraceMesh(mesh), FromMesh3d(id)));
            }
            None => {
                // Not loaded (yet), removed, or not traceable: nothing is traced for it.
                commands.entity(entity).remove::<TraceMesh>();
            }
        };
    for (entity, handle) in &needs {
        give(entity, handle.id());
    }
    if !changed.is_empty() {
        for (entity, handle, _) in &all {
            if changed.contains(&handle.id()) && !needs.contains(entity) {
                give(entity, handle.id());
            }
        }
    }
    // Forget assets no entity uses any more.
    if !changed.is_empty() || !needs.is_empty() {
        let used: std::collections::HashSet<AssetId<Mesh>> = all
            .iter()
            .map(|(_, h, _)| h.id())
            .chain(needs.iter().map(|(_, h)| h.id()))
            .collect();
        bridged.meshes.retain(|id, _| used.contains(id));
    }
}

#[cfg(test)]
mod tests {
    use bevy_asset::RenderAssetUsages;

    use super::*;

    fn mesh(topology: PrimitiveTopology, positions: &[[f32; 3]], indices: Option<Indices>) -> Mesh {
        let mut m = Mesh::new(topology, RenderAssetUsages::default());
        m.insert_attribute(Mesh::ATTRIBUTE_POSITION, positions.to_vec());
        if let Some(i) = indices {
            m.insert_indices(i);
        }
        m
    }

    const QUAD: [[f32; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
    ];

    fn corners(m: &TriangleMesh) -> Vec<[Vec3; 3]> {
        m.indices
            .iter()
            .map(|t| t.map(|k| m.positions[k as usize]))
            .collect()
    }

    #[test]
    fn lists_strips_and_unindexed_meshes_give_the_triangles_bevy_gives() {
        let indexed = [
            mesh(
                PrimitiveTopology::TriangleList,
                &QUAD,
                Some(Indices::U16(vec![0, 1, 2, 2, 1, 3])),
            ),
            mesh(
                PrimitiveTopology::TriangleList,
                &QUAD,
                Some(Indices::U32(vec![0, 1, 2, 2, 1, 3])),
            ),
            mesh(
                PrimitiveTopology::TriangleStrip,
                &QUAD,
                Some(Indices::U32(vec![0, 1, 2, 3])),
            ),
        ];
        let mut want = None;
        for m in &indexed {
            let bevy: Vec<[Vec3; 3]> = m.triangles().unwrap().map(|t| t.vertices).collect();
            let ours = corners(&triangle_mesh("quad", m).unwrap());
            assert_eq!(ours, bevy, "{:?}", m.primitive_topology());
            want = Some(bevy);
        }
        // Bevy's `triangles` wants indices: unindexed meshes must give the same as indexed.
        let want = want.unwrap();
        let strip = mesh(PrimitiveTopology::TriangleStrip, &QUAD, None);
        let six = [QUAD[0], QUAD[1], QUAD[2], QUAD[2], QUAD[1], QUAD[3]];
        let list = mesh(PrimitiveTopology::TriangleList, &six, None);
        for m in [strip, list] {
            assert_eq!(corners(&triangle_mesh("quad", &m).unwrap()), want);
        }
    }

    #[test]
    fn meshes_without_triangles_are_refused_with_their_name() {
        let lines = mesh(PrimitiveTopology::LineList, &QUAD, None);
        let e = triangle_mesh("wire", &lines).unwrap_err();
        assert!(
            e.to_string().contains("wire") && e.to_string().contains("LineList"),
            "{e}"
        );
        let empty = Mesh::new(
            PrimitiveTopology::TriangleList,
            RenderAssetUsages::default(),
        );
        assert_eq!(
            triangle_mesh("nothing", &empty),
            Err(BridgeError::NoPositions {
                mesh: "nothing".into()
            })
        );
        let bad = mesh(
            PrimitiveTopology::TriangleList,
            &QUAD,
            Some(Indices::U32(vec![0, 1, 9])),
        );
        assert!(matches!(
            triangle_mesh("bad", &bad),
            Err(BridgeError::Index {
                index: 9,
                vertices: 4,
                ..
            })
        ));
    }
}
