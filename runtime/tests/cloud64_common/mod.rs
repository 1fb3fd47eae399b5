//! Shared helpers for the cloud64 accuracy tests:
//! the example scenes, the Mitsuba reference images, and renders of a
//! strided subset of pixels.
#![allow(dead_code)]

use std::path::PathBuf;

use nimbus_runtime::build::{Overrides, Scene, load};
use nimbus_runtime::film::Film;
use nimbus_runtime::render::render_pixel;
use nimbus_runtime::transport::{Counters, Scratch};

pub use nimbus_tests::reference;
pub use nimbus_tests::{mean_rgb, rmse_rgb};

pub fn example(name: &str) -> PathBuf {
    nimbus_tests::examples().join(name)
}

pub fn load_scene(name: &str, spp: u32, seed: u64) -> Scene {
    let ov = Overrides { spp: Some(spp), seed: Some(seed), ..Overrides::default() };
    load(&example(name), &ov).unwrap_or_else(|e| panic!("{e}"))
}

/// The reference image: (width, height, RGB per pixel, row 0 at the top).
pub fn reference_image(file: &str) -> (usize, usize, Vec<[f32; 3]>) {
    let path = reference("cloud64").join(file);
    let (w, h, ch) = nimbus_runtime::output::read_exr_channels(&path).unwrap();
    let get = |n: &str| &ch.iter().find(|(c, _)| c == n).unwrap_or_else(|| panic!("{n} in {file}")).1;
    let (r, g, b) = (get("R"), get("G"), get("B"));
    (w, h, (0..w * h).map(|i| [r[i], g[i], b[i]]).collect())
}

/// The pixels of a 256x256 image on a lattice of step `stride`, offset
/// `offset` in both axes.
pub fn lattice(stride: u32, offset: u32) -> Vec<(u32, u32)> {
    let mut v = Vec::new();
    let mut y = offset;
    while y < 256 {
        let mut x = offset;
        while x < 256 {
            v.push((x, y));
            x += stride;
        }
        y += stride;
    }
    v
}

/// Renders `pixels` of `scene` on two threads (each pixel's samples depend
/// only on the seed, the pixel and the sample index, so the split does not
/// change the result).
pub fn render_pixels(scene: &Scene, pixels: &[(u32, u32)]) -> (Vec<[f32; 3]>, Counters) {
    let half = pixels.len() / 2;
    let work = |part: &[(u32, u32)]| {
        let mut scratch = Scratch::default();
        let mut ctr = Counters::default();
        let mut out = Vec::with_capacity(part.len());
        let mut film = Film::new(scene.settings.width, scene.settings.height);
        for &(x, y) in part {
            let nans = render_pixel(scene, x, y, film.pixel_mut(x, y), &mut scratch, &mut ctr);
            assert_eq!(nans, 0, "NaN samples at pixel ({x}, {y})");
            out.push(film.rgb(x, y));
        }
        (out, ctr)
    };
    let (a, b) = std::thread::scope(|s| {
        let h = s.spawn(|| work(&pixels[half..]));
        let a = work(&pixels[..half]);
        (a, h.join().unwrap())
    });
    let mut ctr = a.1;
    ctr.add(&b.1);
    let mut out = a.0;
    out.extend(b.0);
    (out, ctr)
}
