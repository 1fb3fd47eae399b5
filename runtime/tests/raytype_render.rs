//! `raytype()` is the calling ray's type (issue 17, item 7): a glowing box
//! whose emission is gated by `raytype("camera")` is seen directly as
//! bright as an ungated one, but lights nothing: a white scattering box
//! beside it, lit only by the glow (black sky, no lights), is black under
//! the gated glow and lit under the ungated one. A second pair tests the
//! other side: emission only for rays that are *not* camera rays is
//! invisible directly yet lights the scatterer exactly as the ungated one
//! (the media light's sample is evaluated for its shadow ray).
//!
//! (The media light's emission cells are built before rendering, with no
//! calling ray, so `raytype()` is 0 there: the camera-only glow is not a
//! media light, and its directly seen emission comes from the flights'
//! own estimator instead, equal in expectation.)

use crate::render_common;

use std::sync::Arc;

use glam::Vec3;
use nimbus_runtime::build::Scene;
use nimbus_runtime::geometry::Aabb;
use nimbus_runtime::media::volume::{ShadedVolume, VolumeOptions, compile};
use nimbus_runtime::media::{Medium, MediumRegion};
use nimbus_runtime::settings::Strategy;
use render_common::*;

const SCATTER: &str = "volume white() { Ci = 2 * isotropic(); }";

fn shaded(file: &str, src: &str, min: Vec3, max: Vec3) -> Medium {
    let m = compile::compile_source(file, src).unwrap();
    let opts = VolumeOptions {
        name: file.into(),
        region: Some(MediumRegion::Box(Aabb::new(min, max))),
        ..VolumeOptions::default()
    };
    Medium::Shaded(Arc::new(ShadedVolume::new(&m, &[], None, &opts).unwrap()))
}

/// Glow on the right (emission gated by `gate`), scatterer on the left.
fn glow_scene(gate: &str) -> Scene {
    let glow =
        format!("volume glow() {{ float on = {gate}; Ci = on * 4 * emission() + 0.5 * absorption(); }}");
    let (w, h) = (20, 8);
    let mut st = settings(w, h, Strategy::Mis);
    st.spp = 32;
    let half = Vec3::new(0.6, 0.6, 0.75);
    let media = vec![
        shaded("white.osl", SCATTER, Vec3::new(-1.25, 0.0, 0.0) - half, Vec3::new(-1.25, 0.0, 0.0) + half),
        shaded("glow.osl", &glow, Vec3::new(1.25, 0.0, 0.0) - half, Vec3::new(1.25, 0.0, 0.0) + half),
    ];
    let fov = 2.0 * (2.5f32 / 20.0).atan().to_degrees();
    scene(st, camera(Vec3::Z * 20.0, Vec3::ZERO, fov, w, h), vec![], vec![], media)
}

/// Mean radiance (sum of channels) over the pixels of one box.
fn box_mean(sc: &Scene, right: bool) -> f32 {
    let xs = if right { 13..17 } else { 3..7 };
    let mut s = 0.0;
    let mut n = 0;
    for y in 2..6 {
        for x in xs.clone() {
            let e = estimate(sc, [x as f32 + 0.5, y as f32 + 0.5], 128, 7);
            s += e.mean[0] + e.mean[1] + e.mean[2];
            n += 1;
        }
    }
    s / n as f32
}

#[test]
fn emission_gated_by_the_camera_ray_type_is_seen_but_lights_nothing() {
    let ungated = glow_scene("1");
    let camera_only = glow_scene("raytype(\"camera\")");
    let indirect_only = glow_scene("1 - iscameraray()");
    let (glow_u, white_u) = (box_mean(&ungated, true), box_mean(&ungated, false));
    let (glow_c, white_c) = (box_mean(&camera_only, true), box_mean(&camera_only, false));
    let (glow_i, white_i) = (box_mean(&indirect_only, true), box_mean(&indirect_only, false));
    println!(
        "ungated: glow {glow_u}, white {white_u}; camera only: {glow_c}, {white_c}; not camera: {glow_i}, {white_i}"
    );
    assert!(glow_u > 1.0 && white_u > 0.02, "the ungated glow is seen and lights the scatterer");
    // Seen directly: the same camera rays, the same emission.
    assert!((glow_c - glow_u).abs() < 0.05 * glow_u, "{glow_c} vs {glow_u}");
    // ... but nothing the scatterer receives comes from a camera ray.
    assert_eq!(white_c, 0.0);
    // Not for camera rays: invisible (only the scatterer's light seen
    // through the glow's absorption remains) yet lighting the scatterer.
    assert!(glow_i < 0.05 * glow_u, "{glow_i}");
    // Every ray that brings the glow's light to the scatterer is a
    // shadow or scattered ray, so it lights it exactly as the ungated one.
    assert!((white_i - white_u).abs() <= 1e-5 * white_u, "{white_i} vs {white_u}");
}
