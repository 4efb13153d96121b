//! Ray queries for the game (`kinetrace::trace::RayCast`) against brute force in f32 over the
//! posed world-space triangles of the frame: skinned and morphing meshes as drawn this frame
//! (not their bind pose), every answer (entity, triangle, t, point, normal, barycentrics),
//! closest and any hit, single rays and batches, with entity filters.

mod common;

use bevy_ecs::prelude::*;
use bevy_ecs::system::RunSystemOnce;
use common::WorldSoup;
use glam::Vec3;
use kinetrace::engine::geometry::{WatertightRay, intersect_watertight};
use kinetrace::prelude::*;
use kinetrace::trace::{RayCast, RayFilter, RayHit};

/// Rays from a ring around the scene's box toward points inside it (seeded).
fn rays(bounds: Aabb, n: usize) -> Vec<Ray> {
    let (c, r) = (bounds.center(), 0.5 * bounds.diagonal());
    let mut seed = 0x2545_f491_u32;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        seed as f32 / u32::MAX as f32
    };
    (0..n)
        .map(|_| {
            let a = next() * std::f32::consts::TAU;
            let origin = c + Vec3::new(a.cos() * 2.0 * r, (next() - 0.3) * r, a.sin() * 2.0 * r);
            let aim = bounds.min + (bounds.max - bounds.min) * Vec3::new(next(), next(), next());
            Ray::new(origin, aim - origin, 0.0, f32::INFINITY)
        })
        .collect()
}

/// The brute force's closest hit among the entities `filter` admits, as a `RayHit`.
fn want(soup: &WorldSoup, ray: &Ray, filter: &RayFilter) -> Option<RayHit> {
    let mut wr = WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar);
    let mut best: Option<(f32, u32, f32, f32)> = None;
    for (i, tri) in soup.triangles.triangles().iter().enumerate() {
        if !filter.admits(soup.owner(i as u32).0) {
            continue;
        }
        if let Some((t, u, v)) = intersect_watertight(&wr, tri) {
            wr.tfar = t;
            best = Some((t, i as u32, u, v));
        }
    }
    let (t, i, u, v) = best?;
    let (entity, triangle) = soup.owner(i);
    let tri = soup.triangles.triangles()[i as usize];
    let mut normal = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
    if normal.dot(ray.dir) > 0.0 {
        normal = -normal;
    }
    Some(RayHit {
        entity,
        t,
        point: ray.at(t),
        normal,
        triangle,
        barycentrics: (u, v),
    })
}

fn same(what: &str, got: Option<RayHit>, want: Option<RayHit>) {
    match (got, want) {
        (None, None) => {}
        (Some(g), Some(w)) => {
            assert_eq!((g.entity, g.triangle), (w.entity, w.triangle), "{what}");
            let tol = 1e-4 * w.t.max(1.0);
            assert!((g.t - w.t).abs() <= tol, "{what}: t {} vs {}", g.t, w.t);
            assert!(
                g.point.distance(w.point) <= tol * ray_len(&w),
                "{what}: point"
            );
            assert!(
                g.normal.dot(w.normal) > 0.9999,
                "{what}: normal {} vs {}",
                g.normal,
                w.normal
            );
            assert!(
                (g.barycentrics.0 - w.barycentrics.0).abs() < 1e-3,
                "{what}: u"
            );
            assert!(
                (g.barycentrics.1 - w.barycentrics.1).abs() < 1e-3,
                "{what}: v"
            );
        }
        _ => panic!("{what}: {got:?} vs {want:?}"),
    }
}

fn ray_len(h: &RayHit) -> f32 {
    (h.point.length() / h.t.max(1e-6)).max(1.0)
}

/// Per filter: closest hits one ray at a time, as a batch, and any-hit answers.
type Answers = (Vec<Option<RayHit>>, Vec<Option<RayHit>>, Vec<bool>);

fn check(scene: &str, frame: u64) {
    let settings = RenderSettings {
        width: 8,
        height: 8,
        tile: 8,
        ..RenderSettings::default()
    };
    let mut sa = kinetrace::scene_app(
        &common::asset(scene),
        settings,
        kinetrace::Stages::TraceOnly,
    )
    .unwrap();
    sa.app.world_mut().resource_mut::<FrameClock>().frame = frame;
    sa.app.update();
    let world = sa.app.world_mut();
    let posed = WorldSoup::of(world, true);
    let bind = WorldSoup::of(world, false);
    let bounds = Aabb::from_points(posed.triangles.triangles().iter().flatten().copied());
    let rays = rays(bounds, 300);
    let deforming: Vec<Entity> = world
        .query_filtered::<Entity, With<PosedVertices>>()
        .iter(world)
        .collect();
    assert!(!deforming.is_empty(), "{scene}: nothing deforms");
    let filters = [
        RayFilter::All,
        RayFilter::Except(deforming.clone()),
        RayFilter::Only(deforming.clone()),
    ];
    let got: Vec<Answers> = world
        .run_system_once({
            let (rays, filters) = (rays.clone(), filters.clone());
            move |cast: RayCast| {
                filters
                    .iter()
                    .map(|f| {
                        let one: Vec<Option<RayHit>> =
                            rays.iter().map(|r| cast.closest(r, f)).collect();
                        (one, cast.closest_many(&rays, f), cast.any_many(&rays, f))
                    })
                    .collect::<Vec<_>>()
            }
        })
        .unwrap();
    let mut on_deforming = 0;
    let mut bind_differs = 0;
    for (f, (filter, (one, many, any))) in filters.iter().zip(&got).enumerate() {
        for (i, ray) in rays.iter().enumerate() {
            let w = want(&posed, ray, filter);
            let what = format!("{scene} frame {frame} filter {f} ray {i}");
            same(&what, one[i], w);
            same(&format!("{what} (batch)"), many[i], w);
            assert_eq!(any[i], w.is_some(), "{what}: any");
            if f == 0 && w.is_some_and(|h| deforming.contains(&h.entity)) {
                on_deforming += 1;
                let b = want(&bind, ray, filter);
                bind_differs +=
                    usize::from(b.map(|h| (h.triangle, h.t)) != w.map(|h| (h.triangle, h.t)));
            }
        }
    }
    assert!(
        on_deforming > 10,
        "{scene}: {on_deforming} rays hit a deforming mesh"
    );
    assert!(
        bind_differs > 0,
        "{scene}: the pose is not the bind pose on any ray hit"
    );
}

#[test]
fn ray_queries_hit_the_skinned_fox_as_drawn() {
    check("fox.glb", 12);
}

#[test]
fn ray_queries_hit_the_robot_skinned_and_morphed_as_drawn() {
    check("robot.glb", 40);
}
