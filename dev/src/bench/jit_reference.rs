//! Hand-written Rust versions of library shaders, for `nimbus-dev bench jit`:
//! the same computation as the `.osl` source with its default parameters,
//! written as a Rust programmer would, calling `nimbus_lang::library`
//! directly (the same noise, spline and colour code the JIT calls). rustc
//! compiles them with full optimisation and inlining, so they are the
//! practical speed limit for the JIT.
//!
//! Each returns the shader's outputs flattened to floats (in declaration
//! order) followed by its `Ci` (see [`flat_ci`]), which the bench compares
//! with the JIT's before timing anything. Closures are written the way a
//! renderer's hand-written medium would: the coefficients directly (sigma_a,
//! one lobe's sigma_s and g, emission), not through `ClosureValue`'s
//! algebra, so the twins stay the practical limit.

use nimbus_lang::closure::{ClosureValue, Lobe};
use nimbus_lang::globals::ShaderGlobals;
use nimbus_lang::library::{color, math, noise, spline};

/// A reference shader: its library file name and its evaluation.
pub struct Reference {
    pub shader: &'static str,
    pub eval: fn(&ShaderGlobals, &mut Vec<f32>),
}

pub const REFERENCES: &[Reference] = &[
    Reference { shader: "fbm_fog", eval: fbm_fog },
    Reference { shader: "fire_ramp", eval: fire_ramp },
    Reference { shader: "root_volume", eval: root_volume },
    Reference { shader: "smoke_remap", eval: smoke_remap },
    Reference { shader: "group:smoke", eval: group_smoke },
];

/// Float parameters the bench binds to the sample's `u` global, by shader
/// (in all three versions). For a group the parameter is a field bound by
/// name: the bench links the group with that field offered.
pub const VARYING: &[(&str, &str)] =
    &[("fire_ramp", "heat"), ("smoke_remap", "density"), ("group:smoke", "density")];

/// `Ci` as floats: emission, sigma_a, diffuse, then each lobe's sigma_s
/// and g.
pub fn flat_ci(ci: &ClosureValue, out: &mut Vec<f32>) {
    out.extend(ci.emission);
    out.extend(ci.sigma_a);
    out.extend(ci.diffuse);
    let n = (ci.lobe_count as usize).min(ci.lobes.len());
    for l in &ci.lobes[..n] {
        out.extend(l.sigma_s);
        out.push(l.g);
    }
}

/// `fbm_fog` with its defaults: frequency 1, 6 octaves, lacunarity 2, gain
/// 0.5, no velocity, no evolution (4D noise at w = 7.31 i), amplitude 1;
/// `transform("object", P)` is the identity in Nimbus (world = object
/// space for volume shaders), which the JIT applies as a matrix product
/// and Rust as a copy, a difference that can only change the sign of a
/// zero.
fn fbm_fog(g: &ShaderGlobals, out: &mut Vec<f32>) {
    let (frequency, octaves, lacunarity, gain, amplitude, evolution) =
        (1.0f32, 6, 2.0f32, 0.5f32, 1.0f32, 0.0f32);
    let velocity = [0.0f32; 3];
    let p: [f32; 3] = std::array::from_fn(|k| (g.P[k] - velocity[k] * g.time) * frequency);
    let t = evolution * g.time;
    let (mut sum, mut amp, mut norm) = (0.0f32, 1.0f32, 0.0f32);
    let mut pp = p;
    for i in 0..octaves {
        let n = noise::perlin4(pp, t + 7.31 * i as f32);
        sum += amp * n;
        norm += amp;
        amp *= gain;
        pp = pp.map(|x| x * lacunarity);
    }
    let n = if norm > 0.0 { sum / norm } else { 0.0 };
    out.push(amplitude.max(0.0) * math::clamp(0.5 + 0.5 * n, 0.0, 1.0));
    flat_ci(&ClosureValue::NULL, out);
}

/// `fire_ramp` with its defaults except `heat`, which the bench binds to
/// the sample's `u` (in [0, 1]) in every version, so the samples differ
/// (with the default `heat = 0` they would all be the same). Outputs `Le`
/// and `kelvin`; the defaults make the ramp, tint, saturation, contrast
/// and density coupling identities, which rustc folds (the JIT folds
/// only what the optimizer proves).
fn fire_ramp(g: &ShaderGlobals, out: &mut Vec<f32>) {
    let (min_kelvin, max_kelvin, intensity, fuel, fuel_boost) = (800.0f32, 2200.0f32, 4.0f32, 0.0f32, 0.5f32);
    let ramp = [1.0f32; 4];
    let k = math::mix(min_kelvin, max_kelvin, math::clamp(g.u + fuel_boost * fuel.max(0.0), 0.0, 1.0));
    let h = math::clamp((k - min_kelvin) / (max_kelvin - min_kelvin).max(1e-3), 0.0, 1.0);
    let shape = spline::spline(spline::Basis::Linear, h, &ramp).max(0.0);
    let coupling = math::mix(1.0, 1.0f32.max(0.0), math::clamp(0.0, 0.0, 1.0));
    let le = if k > 0.0 {
        let c = color::blackbody(k);
        let lum = color::luminance(c);
        let reference = color::luminance(color::blackbody(max_kelvin.max(1.0)));
        if lum > 0.0 && reference > 0.0 {
            let brightness = math::pow(lum / reference, 1.0f32.max(0.0));
            c.map(|x| {
                math::mix(1.0, x / lum, math::clamp(1.0, 0.0, 1.0)) * 1.0 * brightness * intensity.max(0.0)
            })
        } else {
            [0.0; 3]
        }
    } else {
        [0.0; 3]
    };
    out.extend(le.map(|x| x * shape * coupling));
    out.push(k);
    flat_ci(&ClosureValue::NULL, out);
}

/// The root shader's closure and `sigma_t_out` for coefficients written
/// directly: HG lobe (sigma_s, g), absorption sigma_a, emission `le`.
fn root_closure(sigma_s: [f32; 3], sigma_a: [f32; 3], le: [f32; 3], g: f32, out: &mut Vec<f32>) {
    out.extend([0, 1, 2].map(|k| sigma_s[k] + sigma_a[k]));
    let mut ci = ClosureValue { emission: le, sigma_a, lobe_count: 1, ..ClosureValue::NULL };
    ci.lobes[0] = Lobe::hg(sigma_s, g);
    flat_ci(&ci, out);
}

/// `root_volume` with its defaults.
fn root_volume(_g: &ShaderGlobals, out: &mut Vec<f32>) {
    let density = 1.0f32;
    let (scattering, absorption, emission) = ([0.8f32; 3], [0.1f32; 3], [0.0f32; 3]);
    let (emission_scale, anisotropy) = (1.0f32, 0.0f32);
    let d = density.max(0.0);
    let sigma_s = scattering.map(|x| x * d);
    let sigma_a = absorption.map(|x| x * d);
    let le = emission.map(|x| x * emission_scale);
    let g = math::clamp(anisotropy, -0.99, 0.99);
    root_closure(sigma_s, sigma_a, le, g, out);
}

/// `nimbus_effects.h`'s `nimbus_smoke_remap` (Perlin bias/gain through the
/// library's safe `pow` and `log`).
fn remap(density: f32, threshold: f32, in_max: f32, gamma: f32, gain: f32, scale: f32) -> f32 {
    let bias = |t: f32, b: f32| math::pow(t, math::log(b) / math::log(0.5));
    let d = density - threshold;
    if d.is_nan() || d <= 0.0 {
        return 0.0;
    }
    let t = math::clamp(d / (in_max - threshold).max(1e-6), 0.0, 1.0);
    let t = math::pow(t, 1.0 / gamma.max(0.01));
    let g = math::clamp(gain, 0.01, 0.99);
    let t = if t < 0.5 { 0.5 * bias(2.0 * t, 1.0 - g) } else { 1.0 - 0.5 * bias(2.0 - 2.0 * t, 1.0 - g) };
    t * scale.max(0.0)
}

/// `nimbus_box_falloff` with width 0 (a hard box, the default).
fn inside_box(p: [f32; 3], lo: [f32; 3], hi: [f32; 3]) -> f32 {
    let inside = (0..3).all(|a| (p[a] - lo[a]).min(hi[a] - p[a]) >= 0.0);
    if inside { 1.0 } else { 0.0 }
}

/// `smoke_remap` with its defaults except `density`, bound to the sample's
/// `u`: outputs `result`, `scattering_color`, `absorption_color`.
fn smoke_remap(g: &ShaderGlobals, out: &mut Vec<f32>) {
    let fade = inside_box(g.P, [-1.0e6; 3], [1.0e6; 3]);
    out.push(fade * remap(g.u, 0.02, 1.0, 1.0, 0.5, 1.0));
    let a = [0.8f32; 3].map(|x| math::clamp(x, 0.0, 1.0));
    let sigma_t = 1.0f32.max(0.0);
    out.extend(a.map(|x| x * sigma_t));
    out.extend(a.map(|x| (1.0 - x) * sigma_t));
    flat_ci(&ClosureValue::NULL, out);
}

/// `group:smoke` (`shaders/groups/smoke.group`) with a `density` field
/// bound by name, here the sample's `u`: the remap (threshold 0.05, gamma
/// 1.2) into the root shader's density, scattering 0.7, absorption 0.15.
fn group_smoke(g: &ShaderGlobals, out: &mut Vec<f32>) {
    let fade = inside_box(g.P, [-1.0e6; 3], [1.0e6; 3]);
    let density = fade * remap(g.u, 0.05, 1.0, 1.2, 0.5, 1.0);
    let d = density.max(0.0);
    root_closure([0.7 * d; 3], [0.15 * d; 3], [0.0; 3], 0.0, out);
}
