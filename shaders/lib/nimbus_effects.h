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

#endif
