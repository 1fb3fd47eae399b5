// nimbus_phase.h -- phase functions built from the volume closures.
//
// mie_droplets(diameter): the Mie phase function of water droplets of the
// given diameter (micrometres; fog is about 2-20, cloud droplets 10-20),
// approximated as Jendersie and d'Eon 2023 do ("An Approximate Mie
// Scattering Function for Fog and Cloud Rendering", SIGGRAPH talks, and
// its supplement): a Henyey-Greenstein lobe and a Draine lobe,
//
//     (1 - w_d) * henyey_greenstein(g_hg) + w_d * draine(g_d, alpha),
//
// with (g_hg, g_d, alpha, w_d) fitted to the diameter piecewise, as
// Cycles' Volume Scatter node applies the supplement's fits. The weight of
// the result is sigma_s, as for any phase closure:
//
//     Ci = density * scatter_color * mie_droplets(10);
//
// The runtime's `nimbus_runtime::phase::mie_fit` is the same mapping (a
// test holds them equal).

#pragma once

#ifndef NIMBUS_PHASE_H
#define NIMBUS_PHASE_H

// The fitted parameters for diameter `d` (micrometres; below 0 counts as 0).
void mie_droplet_fit(float diameter, output float g_hg, output float g_d,
                     output float alpha, output float w_d)
{
    float d = diameter > 0 ? diameter : 0;
    if (d <= 0.1) {
        // Small droplets: nearly Rayleigh (Draine with a large alpha).
        g_hg = 13.8 * d * d;
        g_d = 1.1456 * d * sin(9.29044 * d);
        alpha = 250;
        w_d = 0.252977 - 312.983 * pow(d, 4.3);
    }
    else if (d < 1.5) {
        float l = log(d);
        float a = (l - 0.238604) * (l + 1.00667);
        float b = 0.507522 - 0.15677 * l;
        float c = 1.19692 * cos(a / b) + 1.37932 * l + 0.0625835;
        g_hg = 0.862 - 0.143 * l * l;
        g_d = 0.379685 * cos(c) + 0.344213;
        alpha = 250;
        w_d = 0.146209 * cos(3.38707 * l + 2.11193) + 0.316072 + 0.0778917 * l;
    }
    else if (d < 5) {
        float l = log(d);
        float ll = log(l);
        g_hg = 0.0604931 * ll + 0.940256;
        g_d = 0.500411 - 0.081287 / (-2 * l + tan(l) + 1.27551);
        alpha = 7.30354 * l + 6.31675;
        w_d = 0.026914 * (l - cos(5.68947 * (ll - 0.0292149))) + 0.3764;
    }
    else {
        // Fog and cloud droplets (the paper's main fit, 5 to 50).
        g_hg = exp(-0.0990567 / (d - 1.67154));
        g_d = exp(-2.20679 / (d + 3.91029) - 0.428934);
        alpha = exp(3.62489 - 8.29288 / (d + 5.52825));
        w_d = exp(-0.599085 / (d - 0.641583) - 0.665888);
    }
}

closure color mie_droplets(float diameter)
{
    float g_hg, g_d, alpha, w_d;
    mie_droplet_fit(diameter, g_hg, g_d, alpha, w_d);
    return (1 - w_d) * henyey_greenstein(g_hg) + w_d * draine(g_d, alpha);
}

#endif
