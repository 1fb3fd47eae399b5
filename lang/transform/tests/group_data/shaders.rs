//! The test shaders of the group tests, resolved by name like library
//! shaders (`LibraryResolver::library`).

/// Test shaders, resolved by name like library shaders.
pub const SHADERS: &[(&str, &str)] = &[
    ("src.osl", "shader src(float x = 1.0, output float out = 0.0) { out = x * 2.0; }"),
    (
        "probe.osl",
        "shader probe(float a = 3.0, float b = 4.0, float c = b + 1.0, output float oa = 0.0, \
         output float ob = 0.0, output float oc = 0.0) { oa = a; ob = b; oc = c; }",
    ),
    ("usefield.osl", "shader usefield(float density = 0.5, output float o = 0.0) { o = density; }"),
    (
        "root2.osl",
        "shader root2(float density = 1.0, float in1 = 0.0, color tint = 1, \
         output float od = 0.0, output float o1 = 0.0) { od = density; o1 = in1; }",
    ),
    (
        "colfield.osl",
        "shader colfield(color density = 0.5, vector vel = 0, output float o = 0.0, output float ov = 0.0) \
         { o = density[1]; ov = vel[2]; }",
    ),
    (
        "cond.osl",
        "shader cond(float density = 0.3, output float o = 0.0) \
         { if (isconnected(density)) o = density; else o = -1.0; }",
    ),
    (
        "ic.osl",
        "shader ic(float a = 0.0, float b = 0.0, output float o = 0.0, output int ia = -1, \
         output int ib = -1, output int io = -1) { ia = isconnected(a); ib = isconnected(b); \
         io = isconnected(o); o = a + 1.0; }",
    ),
    (
        "collect.osl",
        "shader collect(int i1 = -9, int i2 = -9, int i3 = -9, float f = 0.0, output int r1 = 0, \
         output int r2 = 0, output int r3 = 0, output int rf = 0, output float ff = 0.0) \
         { r1 = i1; r2 = i2; r3 = i3; rf = isconnected(f); ff = f; }",
    ),
    (
        "early.osl",
        "shader early(float x = 0.0, output float o = 5.0) { if (x > 0.0) { o = 1.0; return; } o = 2.0; }",
    ),
    (
        "loopy.osl",
        "shader loopy(int stop = 3, output float o = 0.0) { for (int i = 0; i < 10; i++) { \
         for (int j = 0; j < 10; j++) { if (i == stop && j == 2) { o = i * 10 + j; exit(); } } } o = 100.0; }",
    ),
    (
        "after.osl",
        "shader after(float a = 0.0, float b = 0.0, output float oa = 0.0, output float ob = 0.0) \
         { oa = a; ob = b; }",
    ),
    (
        "ramp.osl",
        "shader ramp(float k[] = {1, 2, 3}, output float n = 0.0, output float s = 0.0) \
         { n = arraylength(k); for (int i = 0; i < arraylength(k); i++) s += k[i] * (i + 1); }",
    ),
    (
        "fa.osl",
        "float f(float x) { return x + 1.0; }\nshader fa(float x = 2.0, output float o = 0.0) { o = f(x); }",
    ),
    (
        "fb.osl",
        "float f(float x) { return x * 10.0; }\nshader fb(float x = 0.0, output float o = 0.0) { o = f(x); }",
    ),
    (
        "sum2.osl",
        "shader sum2(float a = 0.0, float b = 0.0, output float s = 0.0, output float d = 0.0) \
         { s = a + b; d = a - b; }",
    ),
    (
        "noisy.osl",
        "shader noisy(float freq = 1.0, vector offset = 0, output float d = 0.0) \
         { d = noise(\"perlin\", P * freq + offset); }",
    ),
    (
        "shade.osl",
        "volume shade(float density = 1.0, color tint = 1, output color c = 0) \
         { c = tint * density; Ci = emission() * c + absorption() * density; }",
    ),
    (
        "merged.osl",
        "volume merged(output color c = 0) { float d = noise(\"perlin\", P * 3.0 + vector(0.5, 0.25, 0)); \
         c = color(0.5, 0.6, 0.7) * d; Ci = emission() * c + absorption() * d; }",
    ),
];
