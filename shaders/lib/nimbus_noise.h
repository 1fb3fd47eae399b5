// nimbus_noise.h -- the noise banks of the Nimbus shader library, as
// functions, so pattern nodes, effect shaders and shader unit tests share
// one definition.
//
// Every bank is looked up at a point p and an evolution time t: octave i
// reads 4D signed Perlin noise snoise(p * lacunarity^i, t + 7.31 i), so a
// pattern changes shape over time without sliding (t = 0 is a still
// pattern); advection (p - velocity * time) is the caller's, done before
// the call. The fixed offset per octave decorrelates the octaves where
// p * lacunarity^i coincide (p = 0).
//
// Ranges (what the unit tests in shaders/tests/ check over many points):
// OSL's snoise is in [-1, 1], so each normalized sum below is too.
//   nimbus_fbm         [-1, 1]   (sum of amp * n over sum of amp)
//   nimbus_turbulence  [0, 1]    (sum of amp * |n| over sum of amp)
//   nimbus_billow      [0, 1]    (softened |n|: sqrt(n^2 + s^2) - s, rescaled)
//   nimbus_ridged      [0, 1]    (Musgrave's ridged multifractal over its maximum)
//   nimbus_worley      F1 in [0, sqrt(3)], F2 in [F1, sqrt(6)]
//   nimbus_flow_fbm    [-1, 1]   (two advected nimbus_fbm_filtered layers, weights summing to 1)
// Octave counts are clamped to [1, 16] so a bad parameter cannot run away.

#pragma once

#ifndef NIMBUS_NOISE_H
#define NIMBUS_NOISE_H

#define NIMBUS_MAX_OCTAVES 16

int nimbus_octaves(int octaves)
{
    return clamp(octaves, 1, NIMBUS_MAX_OCTAVES);
}

// Fractal Brownian motion: sum of octaves of signed noise, normalized by
// the sum of the amplitudes; in [-1, 1].
float nimbus_fbm(point p, float t, int octaves, float lacunarity, float gain)
{
    float sum = 0.0;
    float amp = 1.0;
    float norm = 0.0;
    point pp = p;
    int n = nimbus_octaves(octaves);
    for (int i = 0; i < n; i++) {
        sum += amp * snoise(pp, t + 7.31 * i);
        norm += amp;
        amp *= gain;
        pp *= lacunarity;
    }
    return norm > 0.0 ? sum / norm : 0.0;
}

// Band-limited fBm: nimbus_fbm with each octave faded out as its
// frequency nears what the sampling footprint `fw` (in p's units, e.g.
// filterwidth(p)) can resolve. Perlin noise of lattice frequency f has
// its energy around f / 2 cycles per unit (one bump per lattice cell), so
// samples fw apart resolve it while fw * f < 1 (Nyquist): an octave has
// full weight for fw * f <= 0.5, none from fw * f >= 1, smoothly between. A faded octave
// contributes its mean, 0, and the normalization is nimbus_fbm's, so the
// mean and the range stay those of nimbus_fbm; with fw = 0 it is
// nimbus_fbm exactly. Octaves that are entirely faded are not evaluated.
float nimbus_fbm_filtered(point p, float t, int octaves, float lacunarity, float gain, float fw)
{
    float sum = 0.0;
    float amp = 1.0;
    float norm = 0.0;
    float f = 1.0;
    point pp = p;
    int n = nimbus_octaves(octaves);
    for (int i = 0; i < n; i++) {
        float w = 1.0 - smoothstep(0.5, 1.0, fw * f);
        if (w > 0.0)
            sum += w * amp * snoise(pp, t + 7.31 * i);
        norm += amp;
        amp *= gain;
        pp *= lacunarity;
        f *= lacunarity;
    }
    return norm > 0.0 ? sum / norm : 0.0;
}

// Two-phase flow noise (Neyret's advected textures, the "flow map" trick):
// detail that moves with a velocity field `vel` without a rest field.
// Each of two layers looks noise up at p - vel * age, where the layer's
// age = phase * period grows with time t and wraps to 0 every `period`;
// the layers' phases are half a period apart, and a triangle weight (0
// where a layer wraps, 1 half a period later) cross-fades them, so the
// wrap is never seen and the detail never stretches further than one
// period's advection. t and period are in vel's time unit (e.g. seconds
// for a velocity in units per second).

// The phase in [0, 1) of flow layer `layer` (0 or 1) at time t.
float nimbus_flow_phase(float t, float period, int layer)
{
    float x = t / max(period, 1.0e-4) + 0.5 * layer;
    return x - floor(x);
}

// The cross-fade weight of a flow layer at `phase`: a triangle, 0 at phase
// 0 and 1 (where the layer wraps), 1 at 0.5. The two layers' weights
// (phases half a period apart) sum to 1 at every time.
float nimbus_flow_weight(float phase)
{
    return 1.0 - fabs(2.0 * phase - 1.0);
}

// Advected band-limited fBm, in [-1, 1] (mean 0): the two flow layers of
// nimbus_fbm_filtered (frequency `frequency` at the advected lookup
// points, evolution time `evolve`), cross-faded. `fw` is the footprint in
// noise units (frequency times the world footprint): octaves finer than it
// fade to the mean, so a huge fw gives 0. With vel = 0 both layers read the
// same point and the noise is static: nimbus_fbm_filtered(p * frequency).
float nimbus_flow_fbm(point p, vector vel, float t, float period, float frequency, float evolve,
                      int octaves, float lacunarity, float gain, float fw)
{
    float per = max(period, 1.0e-4);
    float sum = 0.0;
    for (int k = 0; k < 2; k++) {
        float phase = nimbus_flow_phase(t, per, k);
        float w = nimbus_flow_weight(phase);
        if (w > 0.0) {
            point q = (p - vel * (phase * per)) * frequency;
            sum += w * nimbus_fbm_filtered(q, evolve, octaves, lacunarity, gain, fw);
        }
    }
    return sum;
}

// Turbulence (Perlin): sum of |signed noise|, normalized; in [0, 1].
// Creases where the noise crosses zero, rounded tops: billowy smoke.
float nimbus_turbulence(point p, float t, int octaves, float lacunarity, float gain)
{
    float sum = 0.0;
    float amp = 1.0;
    float norm = 0.0;
    point pp = p;
    int n = nimbus_octaves(octaves);
    for (int i = 0; i < n; i++) {
        sum += amp * fabs(snoise(pp, t + 7.31 * i));
        norm += amp;
        amp *= gain;
        pp *= lacunarity;
    }
    return norm > 0.0 ? sum / norm : 0.0;
}

// Billow: like turbulence, but each octave's |n| is softened to
// sqrt(n^2 + s^2) - s (rescaled so n = +-1 still gives 1), which rounds the
// creases into soft puffy cumulus shapes; softness 0 is turbulence. In [0, 1].
float nimbus_billow(point p, float t, int octaves, float lacunarity, float gain, float softness)
{
    float s = max(softness, 0.0);
    float top = sqrt(1.0 + s * s) - s;
    float sum = 0.0;
    float amp = 1.0;
    float norm = 0.0;
    point pp = p;
    int n = nimbus_octaves(octaves);
    for (int i = 0; i < n; i++) {
        float v = snoise(pp, t + 7.31 * i);
        sum += amp * (sqrt(v * v + s * s) - s) / top;
        norm += amp;
        amp *= gain;
        pp *= lacunarity;
    }
    return norm > 0.0 ? clamp(sum / norm, 0.0, 1.0) : 0.0;
}

// Ridged multifractal (Musgrave): signal = (offset - |n|)^2 weighted by the
// previous octave's signal, so ridges sharpen where they already are. The
// sum is divided by its largest possible value (offset^2 times the sum of
// the amplitudes), so the result is in [0, 1]. offset is clamped to [0, 2].
float nimbus_ridged(point p, float t, int octaves, float lacunarity, float offset, float ridge_gain)
{
    float off = clamp(offset, 0.0, 2.0);
    float weight = 1.0;
    float sum = 0.0;
    float amp = 0.5;
    float norm = 0.0;
    point pp = p;
    int n = nimbus_octaves(octaves);
    for (int i = 0; i < n; i++) {
        // off - |n| may be negative when off < 1; the square keeps it >= 0
        // but the maximum is then max(off, 1 - off)^2: bound by the larger.
        float r = off - fabs(snoise(pp, t + 7.31 * i));
        float signal = r * r * weight;
        weight = clamp(signal * ridge_gain, 0.0, 1.0);
        sum += signal * amp;
        norm += amp;
        amp *= 0.5;
        pp *= lacunarity;
    }
    float peak = max(off, 1.0 - off);
    float top = peak * peak * norm;
    return top > 0.0 ? clamp(sum / top, 0.0, 1.0) : 0.0;
}

// Cellular (Worley) noise with one feature point per unit cell, at
// cell + jitter * cellnoise(cell) + 0.5 * (1 - jitter) (jitter in [0, 1];
// 0 is a regular grid of cell centres). Returns F1, the distance to the
// nearest feature point, and sets F2, the distance to the second nearest.
// The 3x3x3 neighbourhood holds both: F1 <= sqrt(3) (the own cell's point)
// and F2 <= sqrt(6) (a face neighbour's point).
float nimbus_worley(point p, float jitter, output float F2)
{
    float j = clamp(jitter, 0.0, 1.0);
    point cell = point(floor(p[0]), floor(p[1]), floor(p[2]));
    float d1 = 1.0e9;
    float d2 = 1.0e9;
    for (int a = -1; a <= 1; a++)
        for (int b = -1; b <= 1; b++)
            for (int c = -1; c <= 1; c++) {
                point corner = cell + vector(a, b, c);
                vector r = cellnoise(corner);
                float d = distance(p, corner + r * j + 0.5 * (1.0 - j));
                if (d < d1) {
                    d2 = d1;
                    d1 = d;
                } else if (d < d2) {
                    d2 = d;
                }
            }
    F2 = d2;
    return d1;
}

// Domain warp: displaces p by a vector noise `steps` times (each step
// looked up at the already-warped point, at warp_frequency, offset so the
// steps differ); each step moves p by at most `amount` * sqrt(3).
point nimbus_warp(point p, float t, float warp_frequency, float amount, int steps)
{
    point q = p;
    int n = clamp(steps, 0, 8);
    for (int i = 0; i < n; i++) {
        vector w = snoise(q * warp_frequency + vector(17.3 * i, 5.1, -3.7), t);
        q += w * amount;
    }
    return q;
}

#endif
