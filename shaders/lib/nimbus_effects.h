// nimbus_effects.h -- the effect building blocks of the Nimbus shader
// library (smoke remap, fire emission, fog shapes), as functions, so the
// effect shaders and the shader unit tests in shaders/tests/ share one
// definition.
//
// Conventions: densities are unitless multipliers of per-unit-density
// coefficients (1/scene unit); emission is radiance per unit length;
// temperatures are in kelvin; "normalized" inputs are in [0, 1].

#pragma once

#ifndef NIMBUS_EFFECTS_H
#define NIMBUS_EFFECTS_H

// Perlin's bias: bias(0.5, b) == b, bias(0, b) == 0, bias(1, b) == 1.
float nimbus_bias(float t, float b)
{
    return pow(t, log(b) / log(0.5));
}

// Perlin's gain: an S-curve (g > 0.5) or its inverse (g < 0.5) through
// (0.5, 0.5); gain 0.5 is the identity. t in [0, 1], g in (0, 1).
float nimbus_gain(float t, float g)
{
    if (t < 0.5)
        return 0.5 * nimbus_bias(2.0 * t, 1.0 - g);
    return 1.0 - 0.5 * nimbus_bias(2.0 - 2.0 * t, 1.0 - g);
}

// Smoke density remap: densities at or below `threshold` become exactly 0;
// above it the density is normalized over [threshold, in_max], raised to
// 1/gamma, shaped by Perlin gain and multiplied by `scale`. Monotone
// non-decreasing in `density`; in [0, scale].
float nimbus_smoke_remap(float density, float threshold, float in_max, float gamma, float gain, float scale)
{
    float d = density - threshold;
    if (!(d > 0.0))
        return 0.0;
    float t = clamp(d / max(in_max - threshold, 1e-6), 0.0, 1.0);
    t = pow(t, 1.0 / max(gamma, 0.01));
    t = nimbus_gain(t, clamp(gain, 0.01, 0.99));
    return t * max(scale, 0.0);
}

// Fade towards the faces of the box [bmin, bmax]: 0 outside and on the
// faces, 1 deeper than `width` inside, a smoothstep in between (per axis,
// multiplied). width <= 0 gives a hard box.
float nimbus_box_falloff(point p, point bmin, point bmax, float width)
{
    float f = 1.0;
    for (int a = 0; a < 3; a++) {
        float inside = min(p[a] - bmin[a], bmax[a] - p[a]);
        if (inside < 0.0)
            return 0.0;
        if (width > 0.0)
            f *= smoothstep(0.0, width, inside);
    }
    return f;
}

// Fade towards the surface of the sphere (centre, radius): 1 deeper than
// `width` inside, 0 at and beyond the surface.
float nimbus_sphere_falloff(point p, point centre, float radius, float width)
{
    float inside = radius - distance(p, centre);
    if (inside < 0.0)
        return 0.0;
    if (width <= 0.0)
        return 1.0;
    return smoothstep(0.0, width, inside);
}

// Height falloff of a ground layer: 1 at and below the ground, e^(-h / h0)
// at height h above it (h0 = `falloff`, the height over which density drops
// by a factor e), and 0 above `top` (a hard ceiling so fog is bounded).
float nimbus_height_falloff(float height, float ground, float falloff, float top)
{
    float h = height - ground;
    if (h > top - ground)
        return 0.0;
    if (h <= 0.0)
        return 1.0;
    return exp(-h / max(falloff, 1e-4));
}

// Fire temperature: the kelvin temperature of normalized heat h (plus
// `fuel_boost` times the burning fuel), mapped linearly onto
// [min_kelvin, max_kelvin].
float nimbus_fire_kelvin(float heat, float fuel, float fuel_boost, float min_kelvin, float max_kelvin)
{
    float h = clamp(heat + fuel_boost * max(fuel, 0.0), 0.0, 1.0);
    return mix(min_kelvin, max_kelvin, h);
}

// Fire emission at `kelvin`: blackbody hue (optionally desaturated towards
// its luminance and tinted), with a brightness that is the blackbody's
// physical luminance relative to that at `ref_kelvin` raised to `contrast`
// (so emission rises monotonically with temperature, and equals
// `intensity` * tint at ref_kelvin). 0 at or below 0 K.
color nimbus_fire_emission(float kelvin, float ref_kelvin, float intensity, float contrast,
                           float saturation, color tint)
{
    if (!(kelvin > 0.0))
        return color(0.0);
    color c = blackbody(kelvin);
    float lum = luminance(c);
    float ref = luminance(blackbody(max(ref_kelvin, 1.0)));
    if (!(lum > 0.0) || !(ref > 0.0))
        return color(0.0);
    color hue = mix(color(1.0), c / lum, clamp(saturation, 0.0, 1.0));
    float brightness = pow(lum / ref, max(contrast, 0.0));
    return hue * tint * brightness * max(intensity, 0.0);
}

// Erosion of a density by a detail signal n in [-1, 1] (mean 0, e.g.
// nimbus_flow_fbm): the density is multiplied by
// clamp(1 + amount * n * mask, 0, 1), where the mask is 1 where the density
// is thin (the cloud's edge) and `core_amount` deep inside (density >=
// edge_width), smoothly between. The factor never exceeds 1: the noise
// only carves (empty space stays empty, and the density field stays a
// bound of the result, so its majorants hold); n = 0 or amount = 0 is the
// identity.
float nimbus_erode(float density, float n, float amount, float edge_width, float core_amount)
{
    if (!(density > 0.0))
        return 0.0;
    float edge = 1.0 - smoothstep(0.0, max(edge_width, 1.0e-6), density);
    float mask = mix(clamp(core_amount, 0.0, 1.0), 1.0, edge);
    return density * clamp(1.0 + max(amount, 0.0) * n * mask, 0.0, 1.0);
}

// Ember sparkle at p (in ember units: one clump per unit or so): 0.1
// (the glow between embers) to 1 (an ember), from Perlin noise through a
// smoothstep, so embers are soft round clumps that vary continuously with
// p. Its mean, 0.25, is that of the cellnoise threshold it replaces (15%
// of cells at 1, the rest at 0.1), which gave one hard-edged square per
// unit cell: the blocky squares along the ash plume's glowing base.
float nimbus_embers(point p)
{
    return mix(0.1, 1.0, smoothstep(0.57, 0.7, noise(p)));
}

// Pyro emission (after Houdini's Pyro shader's fire): a grid temperature
// is remapped from [t_min, t_max] to u in [0, 1]; u maps linearly onto
// [kelvin_min, kelvin_max]; the colour is that temperature's blackbody
// hue, white-balanced; the brightness rises from exactly 0 at t_min to 1
// at t_max. Works for a kelvin grid (t_min 300, t_max 2500) and a
// normalized one (t_min 0, t_max 1) alike.

// The normalized temperature u of grid value t: 0 at t_min, 1 at t_max,
// linear and unclamped (u <= 0 emits nothing).
float nimbus_pyro_remap(float t, float t_min, float t_max)
{
    return (t - t_min) / max(t_max - t_min, 1.0e-6);
}

// The kelvin temperature of u (clamped to [0, 1]) on [kelvin_min, kelvin_max].
float nimbus_pyro_kelvin(float u, float kelvin_min, float kelvin_max)
{
    return mix(kelvin_min, kelvin_max, clamp(u, 0.0, 1.0));
}

// The CIE XYZ colour (Y = 1) of a blackbody at `kelvin`, from Krystek's
// (1985) rational fit of the Planckian locus in CIE 1960 (u, v), valid
// over 1000-15000 K (clamped to that range): unclipped, unlike the
// rendering-space `blackbody()` (which clips to the gamut, so a fire's
// blackbody has no blue at all below about 1900 K).
color nimbus_planck_xyz(float kelvin)
{
    float T = clamp(kelvin, 1000.0, 15000.0);
    float u = (0.860117757 + 1.54118254e-4 * T + 1.28641212e-7 * T * T)
            / (1.0 + 8.42420235e-4 * T + 7.08145163e-7 * T * T);
    float v = (0.317398726 + 4.22806245e-5 * T + 4.20481691e-8 * T * T)
            / (1.0 - 2.89741816e-5 * T + 1.61456053e-7 * T * T);
    float d = 2.0 * u - 8.0 * v + 4.0;
    float x = 3.0 * u / d;
    float y = 2.0 * v / d;
    return color(x / y, 1.0, (1.0 - x - y) / y);
}

// Bradford's cone responses (LMS) of an XYZ colour, and back.
color nimbus_xyz_to_lms(color x)
{
    return color(0.8951 * x[0] + 0.2664 * x[1] - 0.1614 * x[2],
                 -0.7502 * x[0] + 1.7135 * x[1] + 0.0367 * x[2],
                 0.0389 * x[0] - 0.0685 * x[1] + 1.0296 * x[2]);
}

color nimbus_lms_to_xyz(color l)
{
    return color(0.9869929 * l[0] - 0.1470543 * l[1] + 0.1599627 * l[2],
                 0.4323053 * l[0] + 0.5183603 * l[1] + 0.0492912 * l[2],
                 -0.0085287 * l[0] + 0.0400428 * l[1] + 0.9684867 * l[2]);
}

// The blackbody hue at `kelvin` (luminance 1), white-balanced towards
// `adapt_kelvin`: a von Kries adaptation in Bradford's cone space, the
// cone responses of the (unclipped) blackbody multiplied by
// (white's / adapt_kelvin's blackbody's)^adaptation, then clipped to the
// gamut. adaptation 0 is `blackbody()`'s own hue (fire reads orange-red);
// 1 makes a fire at adapt_kelvin read neutral grey (white), cooler parts
// orange, hotter ones bluish; between, a partial balance. 0 at or below
// 0 K.
color nimbus_blackbody_adapted(float kelvin, float adapt_kelvin, float adaptation)
{
    if (!(kelvin > 0.0))
        return color(0.0);
    float a = clamp(adaptation, 0.0, 1.0);
    color c = color(0.0);
    if (a > 0.0) {
        color white = nimbus_xyz_to_lms(transformc("XYZ", color(1.0)));
        color w = nimbus_xyz_to_lms(nimbus_planck_xyz(max(adapt_kelvin, 1.0)));
        color gain = pow(white / max(w, color(1.0e-6)), a);
        color lms = nimbus_xyz_to_lms(nimbus_planck_xyz(kelvin)) * gain;
        c = max(transformc("XYZ", "rgb", nimbus_lms_to_xyz(lms)), color(0.0));
    } else {
        c = blackbody(kelvin);
    }
    float l = luminance(c);
    return l > 0.0 ? c / l : color(0.0);
}

// The brightness of u in [0, 1]: the blackbody luminance at its kelvin
// temperature, rescaled so it is 0 at kelvin_min (u = 0) and 1 at
// kelvin_max (u >= 1), raised to `contrast` (< 1 brightens the cool parts,
// > 1 darkens them; 0 gives 1 wherever u > 0). Non-decreasing in u; 0 for
// u <= 0.
float nimbus_pyro_brightness(float u, float kelvin_min, float kelvin_max, float contrast)
{
    if (!(u > 0.0))
        return 0.0;
    float x = clamp(u, 0.0, 1.0);
    float l0 = luminance(blackbody(max(kelvin_min, 1.0)));
    float l1 = luminance(blackbody(max(kelvin_max, 1.0)));
    float b = x;
    if (l1 > l0) {
        float l = luminance(blackbody(max(nimbus_pyro_kelvin(x, kelvin_min, kelvin_max), 1.0)));
        b = clamp((l - l0) / (l1 - l0), 0.0, 1.0);
    }
    return pow(b, max(contrast, 0.0));
}

// Pyro emission at normalized temperature u: intensity * brightness * the
// adapted blackbody hue (luminance 1), so luminance(emission) is
// intensity * nimbus_pyro_brightness(u, ...): 0 for u <= 0, `intensity`
// at u >= 1, monotone between.
color nimbus_pyro_emission(float u, float kelvin_min, float kelvin_max, float intensity, float contrast,
                           float adapt_kelvin, float adaptation)
{
    float b = nimbus_pyro_brightness(u, kelvin_min, kelvin_max, contrast);
    if (!(b > 0.0))
        return color(0.0);
    float k = nimbus_pyro_kelvin(u, kelvin_min, kelvin_max);
    return nimbus_blackbody_adapted(k, adapt_kelvin, adaptation) * b * max(intensity, 0.0);
}

#endif
