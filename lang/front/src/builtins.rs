//! THE table of builtin functions: one entry per name, with every overload
//! and its purity. The checker resolves calls against it, the interpreter
//! and the JIT dispatch on it, so they cannot drift apart.
//!
//! # Contract for the phases that execute builtins
//!
//! - A call is identified by a [`BuiltinRef`]: entry `builtin` of [`TABLE`]
//!   and overload `overload` of that entry. [`BuiltinRef::name`] is the OSL
//!   name; dispatch on the name plus the *concrete* types of the call, which
//!   are the IR types of the argument expressions (for `out` parameters, the
//!   type of the storage the pointer names) and of the result expression.
//!   Generic overloads (`T`) are instantiated by the checker, so a `T` in a
//!   signature is one concrete type per call, the same at every `T`.
//! - [`Purity::Pure`] builtins without `out` parameters are lowered to
//!   `ir::Expression::Builtin`; every other call is a
//!   `ir::Statement::CallBuiltin` with pointers for `out` arguments and a
//!   `CallResult` expression for the value (`None` for `void`).
//! - Arguments have already been converted to the parameter types, except
//!   for `?` and `...` positions, which keep the argument's own type.
//! - `isconnected(param)` is the one call whose argument is a pointer
//!   although it is not `out`: the `Argument` expression of the shader
//!   parameter, so the group linker knows which parameter is meant.
//!   `arraylength(a)` is folded by the checker to an int literal.
//! - Volume closures (`emission` ...) are not in this table: they lower to
//!   `ir::Expression::Closure` (see [`CLOSURES`]). Type constructors with a
//!   space name lower to calls of `transform`, `transformc` and `getmatrix`.
//!
//! # Signature mini-language (the strings in [`Overload`])
//!
//! - A type name: `int float color point vector normal matrix string void`.
//! - `T`: a *gentype*, one of `float color point vector normal`; all `T` of
//!   one overload (and its result) are the same type.
//! - `X[]`: an array of `X` of any length (e.g. `float[]`, `T[]`).
//! - `out X`: an output parameter (the argument must be an lvalue of
//!   exactly that type, up to triple relabelling).
//! - `?`: any type, taken as is (e.g. `getattribute`'s output value).
//! - `X...` (last only): zero or more further arguments of type `X`;
//!   `?...` takes any types (`printf`).
//!
//! Overloads that differ only in their result (`noise`, `texture3d`) are
//! chosen by the type the context expects, as OSL does; without a context
//! the first one listed (the `float` form) is used.
//!
//! Semantics follow OSL's `stdosl.h` and language specification; where
//! Nimbus pins a choice (division by zero, `texture3d`'s default value,
//! zero derivatives), it is stated at the entry.

/// A resolved builtin call: entry `builtin` of [`TABLE`], overload
/// `overload` of that entry.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub struct BuiltinRef {
    pub builtin: u16,
    pub overload: u16,
}

impl BuiltinRef {
    pub fn entry(self) -> &'static Builtin {
        &TABLE[self.builtin as usize]
    }
    pub fn name(self) -> &'static str {
        self.entry().name
    }
    /// The signature pattern of this overload.
    pub fn signature(self) -> &'static Overload {
        &self.entry().overloads[self.overload as usize]
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Purity {
    /// No side effects and a value that depends only on the arguments: may
    /// be folded, deduplicated, or removed if unused.
    Pure,
    /// Writes to the log, reads renderer state (spaces, attributes, fields),
    /// or has output arguments.
    Impure,
}

#[derive(Debug)]
pub struct Builtin {
    pub name: &'static str,
    pub purity: Purity,
    pub overloads: &'static [Overload],
}

#[derive(Debug)]
pub struct Overload {
    pub params: &'static [&'static str],
    pub ret: &'static str,
}

impl Overload {
    /// True if any parameter is `out`.
    pub fn has_output(&self) -> bool {
        self.params.iter().any(|p| p.starts_with("out "))
    }
}

/// OSL's spline basis names, the first argument of `spline` and
/// `splineinverse`. Any other name means "linear" in OSL (the checker warns);
/// `nimbus_lang_exec::library::spline::Basis` maps each to its matrix.
pub const SPLINE_BASES: &[&str] = &["catmull-rom", "bezier", "bspline", "hermite", "linear", "constant"];

/// Looks up a builtin by name: its index in [`TABLE`].
pub fn lookup(name: &str) -> Option<u16> {
    TABLE.iter().position(|b| b.name == name).map(|i| i as u16)
}

/// The builtin overload of `name` whose parameter patterns are `params`.
pub fn find_overload(name: &str, params: &[&str]) -> Option<BuiltinRef> {
    let b = lookup(name)?;
    let i = TABLE[b as usize].overloads.iter().position(|o| o.params == params)?;
    Some(BuiltinRef { builtin: b, overload: i as u16 })
}

/// The volume closure primitives (and `diffuse`/`emission` for simple
/// surfaces). Arguments as in OSL / Cycles.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum ClosureKind {
    /// `emission()`: weight = emitted radiance per unit length (volumes).
    Emission,
    /// `absorption()`: weight = sigma_a.
    Absorption,
    /// `henyey_greenstein(float g)`: weight = sigma_s.
    HenyeyGreenstein,
    /// `isotropic()`: weight = sigma_s, g = 0.
    Isotropic,
    /// `anisotropic_vdf(color albedo, color extinction, float g)`:
    /// sigma_s = albedo * extinction, sigma_a = extinction - sigma_s.
    AnisotropicVdf,
    /// `diffuse(normal N)` for simple surfaces.
    Diffuse,
    /// Cycles' `rayleigh()`: weight = sigma_s.
    Rayleigh,
    /// Cycles' `draine(float g, float alpha)`: weight = sigma_s.
    Draine,
    /// Cycles' `fournier_forand(float B, float IOR)`: weight = sigma_s.
    FournierForand,
    /// MaterialX's `medium_vdf(color albedo, float transmission_depth,
    /// color transmission_color, float anisotropy, float ior, int
    /// priority)`: already weighted, as `anisotropic_vdf` (see
    /// `ClosureValue::medium_vdf`).
    MediumVdf,
    /// `transparent()`: accepted in a volume, where it is the null
    /// closure (a volume has no surface to see through; its
    /// transparency is its transmittance).
    Transparent,
}

impl ClosureKind {
    pub fn name(self) -> &'static str {
        match self {
            ClosureKind::Emission => "emission",
            ClosureKind::Absorption => "absorption",
            ClosureKind::HenyeyGreenstein => "henyey_greenstein",
            ClosureKind::Isotropic => "isotropic",
            ClosureKind::AnisotropicVdf => "anisotropic_vdf",
            ClosureKind::Diffuse => "diffuse",
            ClosureKind::Rayleigh => "rayleigh",
            ClosureKind::Draine => "draine",
            ClosureKind::FournierForand => "fournier_forand",
            ClosureKind::MediumVdf => "medium_vdf",
            ClosureKind::Transparent => "transparent",
        }
    }
}

/// The volume (and simple surface) closure primitives, with their OSL
/// parameter types. They lower to `ir::Expression::Closure`.
pub static CLOSURES: &[(&str, ClosureKind, &[&str])] = &[
    ("emission", ClosureKind::Emission, &[]),
    ("absorption", ClosureKind::Absorption, &[]),
    ("henyey_greenstein", ClosureKind::HenyeyGreenstein, &["float"]),
    ("isotropic", ClosureKind::Isotropic, &[]),
    ("anisotropic_vdf", ClosureKind::AnisotropicVdf, &["color", "color", "float"]),
    ("diffuse", ClosureKind::Diffuse, &["normal"]),
    ("rayleigh", ClosureKind::Rayleigh, &[]),
    ("draine", ClosureKind::Draine, &["float", "float"]),
    ("fournier_forand", ClosureKind::FournierForand, &["float", "float"]),
    ("medium_vdf", ClosureKind::MediumVdf, &["color", "float", "color", "float", "float", "int"]),
    ("transparent", ClosureKind::Transparent, &[]),
];

/// A renderer query: a function whose answer the renderer knows. The
/// checker folds each call to its answer (after evaluating the arguments),
/// so the interpreter and the JIT need nothing for them; the ray-type
/// queries (`raytype`, `is*ray`) instead test the calling ray's type bits
/// (`ir::Global::RayType`). A user function of
/// the same name hides the query, as for builtins.
#[derive(Copy, Clone, Debug)]
pub struct RendererQuery {
    pub name: &'static str,
    /// Parameter types (the signature mini-language, without `T`).
    pub params: &'static [&'static str],
    /// The result: `int` or `float`.
    pub ret: &'static str,
    /// The answer, and why it is the answer.
    pub value: f32,
    pub why: &'static str,
}

const RAY: &str = "the calling ray's type, from the renderer (`ShaderGlobals::raytype`, bits of `RAY_TYPES`)";

/// OSL's ray type names and the bits `ShaderGlobals::raytype` holds for
/// them. The renderer sets `camera` on camera rays, `shadow` on shadow
/// rays, `volume_scatter` (with `indirect`) on rays leaving a medium
/// scattering event, and `diffuse` and `reflection` (with `indirect`) on
/// rays leaving a diffuse surface. `raytype(name)` is 1 if the calling
/// ray has the type; an unknown name is 0.
pub const RAY_TYPES: &[(&str, i32)] = &[
    ("camera", 1),
    ("shadow", 2),
    ("reflection", 4),
    ("refraction", 8),
    ("diffuse", 16),
    ("glossy", 32),
    ("singular", 64),
    ("transparent", 128),
    ("volume_scatter", 256),
    ("subsurface", 512),
    ("indirect", 1024),
];

/// The bit of ray type `name` (0 for a name the renderer never sets).
pub const fn ray_type_bit(name: &str) -> i32 {
    // A loop of byte compares, so that the renderer can look its bits up
    // at compile time.
    let n = name.as_bytes();
    let mut i = 0;
    while i < RAY_TYPES.len() {
        let t = RAY_TYPES[i].0.as_bytes();
        if t.len() == n.len() {
            let mut j = 0;
            while j < n.len() && t[j] == n[j] {
                j += 1;
            }
            if j == n.len() {
                return RAY_TYPES[i].1;
            }
        }
        i += 1;
    }
    0
}

const fn rq(
    name: &'static str,
    params: &'static [&'static str],
    ret: &'static str,
    value: f32,
    why: &'static str,
) -> RendererQuery {
    RendererQuery { name, params, ret, value, why }
}

/// The renderer queries of volume shaders. OSL's `isshadowray()` and the
/// like are `raytype("shadow")` and so on, so they answer as `raytype`.
pub static RENDERER_QUERIES: &[RendererQuery] = &[
    rq("backfacing", &[], "int", 0.0, "a volume has no facing, so it is never backfacing"),
    rq("surfacearea", &[], "float", 0.0, "a volume sample is on no surface"),
    rq("raytype", &["string"], "int", 0.0, RAY),
    rq("iscameraray", &[], "int", 0.0, "as `raytype(\"camera\")`"),
    rq("isshadowray", &[], "int", 0.0, "as `raytype(\"shadow\")`"),
    rq("isdiffuseray", &[], "int", 0.0, "as `raytype(\"diffuse\")`"),
    rq("isglossyray", &[], "int", 0.0, "as `raytype(\"glossy\")`"),
    rq("isreflectionray", &[], "int", 0.0, "as `raytype(\"reflection\")`"),
    rq("isrefractionray", &[], "int", 0.0, "as `raytype(\"refraction\")`"),
    rq("isindirectray", &[], "int", 0.0, "as `raytype(\"indirect\")`"),
];

/// The renderer query `name`, if it is one.
pub fn renderer_query(name: &str) -> Option<&'static RendererQuery> {
    RENDERER_QUERIES.iter().find(|q| q.name == name)
}

/// OSL functions and globals Nimbus does not support, with the help line
/// its error shows. The checker reports "`name` is not supported in Nimbus
/// volume shaders" for each, instead of "unknown function".
pub static UNSUPPORTED: &[(&str, &str)] = &[
    ("trace", "volume shaders cannot trace rays; the renderer's integrator does the light transport"),
    ("getmessage", "message passing between shaders is not supported; connect layers instead"),
    ("setmessage", "message passing between shaders is not supported; connect layers instead"),
    ("raylevel", "ray-type dependent shading is not supported; volumes shade every ray type the same"),
    ("fprintf", "shaders cannot write files; use `printf`, which goes to the render log"),
    ("Du", "a volume has no surface parameters u, v; use `Dx`, `Dy`, `Dz` or `filterwidth`"),
    ("Dv", "a volume has no surface parameters u, v; use `Dx`, `Dy`, `Dz` or `filterwidth`"),
    (
        "aastep",
        "not provided yet; `smoothstep(edge - w, edge + w, x)` with `w = filterwidth(x)` does the same",
    ),
    ("texture", "2D texture lookups are not supported; use `texture3d(fieldname, P)` for fields"),
    ("environment", "environment lookups are not supported in volume shaders"),
    ("gettextureinfo", "texture queries are not supported; use `getattribute`"),
    ("pointcloud_search", "point clouds are not supported"),
    ("pointcloud_get", "point clouds are not supported"),
    ("pointcloud_write", "point clouds are not supported"),
    ("dict_find", "dictionary lookups are not supported"),
    ("dict_next", "dictionary lookups are not supported"),
    ("dict_value", "dictionary lookups are not supported"),
    ("regex_search", "regular expressions are not supported"),
    ("regex_match", "regular expressions are not supported"),
    ("displace", "displacement is not supported in Nimbus"),
    ("bump", "displacement is not supported in Nimbus"),
];

/// The help line for an unsupported OSL feature, if `name` is one.
pub fn unsupported(name: &str) -> Option<&'static str> {
    UNSUPPORTED.iter().find(|(n, _)| *n == name).map(|(_, h)| *h)
}

const fn pure(name: &'static str, overloads: &'static [Overload]) -> Builtin {
    Builtin { name, purity: Purity::Pure, overloads }
}
const fn impure(name: &'static str, overloads: &'static [Overload]) -> Builtin {
    Builtin { name, purity: Purity::Impure, overloads }
}
const fn o(params: &'static [&'static str], ret: &'static str) -> Overload {
    Overload { params, ret }
}

/// `T f(T)`
const T_T: &[Overload] = &[o(&["T"], "T")];
/// `T f(T, T)`
const TT_T: &[Overload] = &[o(&["T", "T"], "T")];
/// `int f(int)`, `T f(T)`
const I_I_T_T: &[Overload] = &[o(&["int"], "int"), o(&["T"], "T")];
/// `int f(float)` (classification)
const F_I: &[Overload] = &[o(&["float"], "int")];
/// `float f(float)`
const F_F: &[Overload] = &[o(&["float"], "float")];

/// The result-polymorphic forms of the Perlin-family noises: `noise(p)`,
/// `noise(p, t)` in 1-4D, float or triple results, plus the string-kind
/// forms `noise("perlin", ...)`.
const NOISE: &[Overload] = &[
    o(&["float"], "float"),
    o(&["float", "float"], "float"),
    o(&["point"], "float"),
    o(&["point", "float"], "float"),
    o(&["float"], "color"),
    o(&["float", "float"], "color"),
    o(&["point"], "color"),
    o(&["point", "float"], "color"),
    o(&["float"], "vector"),
    o(&["float", "float"], "vector"),
    o(&["point"], "vector"),
    o(&["point", "float"], "vector"),
    o(&["float"], "point"),
    o(&["float", "float"], "point"),
    o(&["point"], "point"),
    o(&["point", "float"], "point"),
];

/// `noise("kind", ...)`: the generic noise with a kind name (`"perlin"`,
/// `"uperlin"`, `"cell"`, `"hash"`, `"simplex"`, `"usimplex"`, `"gabor"` is
/// rejected at run time).
const NOISE_NAMED: &[Overload] = &[
    o(&["float"], "float"),
    o(&["float", "float"], "float"),
    o(&["point"], "float"),
    o(&["point", "float"], "float"),
    o(&["float"], "color"),
    o(&["float", "float"], "color"),
    o(&["point"], "color"),
    o(&["point", "float"], "color"),
    o(&["float"], "vector"),
    o(&["float", "float"], "vector"),
    o(&["point"], "vector"),
    o(&["point", "float"], "vector"),
    o(&["float"], "point"),
    o(&["float", "float"], "point"),
    o(&["point"], "point"),
    o(&["point", "float"], "point"),
    o(&["string", "float"], "float"),
    o(&["string", "float", "float"], "float"),
    o(&["string", "point"], "float"),
    o(&["string", "point", "float"], "float"),
    o(&["string", "float"], "color"),
    o(&["string", "float", "float"], "color"),
    o(&["string", "point"], "color"),
    o(&["string", "point", "float"], "color"),
    o(&["string", "float"], "vector"),
    o(&["string", "float", "float"], "vector"),
    o(&["string", "point"], "vector"),
    o(&["string", "point", "float"], "vector"),
    o(&["string", "float"], "point"),
    o(&["string", "float", "float"], "point"),
    o(&["string", "point"], "point"),
    o(&["string", "point", "float"], "point"),
];

/// Periodic noises: `pnoise(x, px)`, `pnoise(x, y, px, py)`,
/// `pnoise(p, pp)`, `pnoise(p, t, pp, tp)`, and `pnoise("kind", ...)`.
const PNOISE: &[Overload] = &[
    o(&["float", "float"], "float"),
    o(&["float", "float", "float", "float"], "float"),
    o(&["point", "point"], "float"),
    o(&["point", "float", "point", "float"], "float"),
    o(&["float", "float"], "color"),
    o(&["float", "float", "float", "float"], "color"),
    o(&["point", "point"], "color"),
    o(&["point", "float", "point", "float"], "color"),
    o(&["float", "float"], "vector"),
    o(&["float", "float", "float", "float"], "vector"),
    o(&["point", "point"], "vector"),
    o(&["point", "float", "point", "float"], "vector"),
    o(&["float", "float"], "point"),
    o(&["float", "float", "float", "float"], "point"),
    o(&["point", "point"], "point"),
    o(&["point", "float", "point", "float"], "point"),
    o(&["string", "float", "float"], "float"),
    o(&["string", "float", "float", "float", "float"], "float"),
    o(&["string", "point", "point"], "float"),
    o(&["string", "point", "float", "point", "float"], "float"),
    o(&["string", "float", "float"], "color"),
    o(&["string", "float", "float", "float", "float"], "color"),
    o(&["string", "point", "point"], "color"),
    o(&["string", "point", "float", "point", "float"], "color"),
    o(&["string", "float", "float"], "vector"),
    o(&["string", "float", "float", "float", "float"], "vector"),
    o(&["string", "point", "point"], "vector"),
    o(&["string", "point", "float", "point", "float"], "vector"),
    o(&["string", "float", "float"], "point"),
    o(&["string", "float", "float", "float", "float"], "point"),
    o(&["string", "point", "point"], "point"),
    o(&["string", "point", "float", "point", "float"], "point"),
];

/// `spline(basis, x, knots...)`, `spline(basis, x, T knots[])`,
/// `spline(basis, x, int nknots, T knots[])`; bases `"catmull-rom"`,
/// `"bezier"`, `"bspline"`, `"hermite"`, `"linear"`, `"constant"`.
const SPLINE: &[Overload] = &[
    o(&["string", "float", "T[]"], "T"),
    o(&["string", "float", "int", "T[]"], "T"),
    o(&["string", "float", "T", "T..."], "T"),
];

const SPLINEINVERSE: &[Overload] = &[
    o(&["string", "float", "float[]"], "float"),
    o(&["string", "float", "int", "float[]"], "float"),
    o(&["string", "float", "float", "float..."], "float"),
];

/// `transform` in all of OSL's forms, for points, vectors and normals.
const TRANSFORM: &[Overload] = &[
    o(&["string", "point"], "point"),
    o(&["string", "vector"], "vector"),
    o(&["string", "normal"], "normal"),
    o(&["string", "string", "point"], "point"),
    o(&["string", "string", "vector"], "vector"),
    o(&["string", "string", "normal"], "normal"),
    o(&["matrix", "point"], "point"),
    o(&["matrix", "vector"], "vector"),
    o(&["matrix", "normal"], "normal"),
];

/// The standard library (see `docs/language.md`), in OSL's `stdosl.h` order of topics.
pub static TABLE: &[Builtin] = &[
    // --- math: trigonometry and exponentials (gentype, component-wise) ---
    pure("sin", T_T),
    pure("cos", T_T),
    pure("tan", T_T),
    pure("asin", T_T),
    pure("acos", T_T),
    pure("atan", T_T),
    pure("atan2", TT_T),
    pure("sinh", T_T),
    pure("cosh", T_T),
    pure("tanh", T_T),
    pure("pow", &[o(&["T", "T"], "T"), o(&["T", "float"], "T")]),
    pure("exp", T_T),
    pure("exp2", T_T),
    pure("expm1", T_T),
    pure("log", &[o(&["T"], "T"), o(&["T", "float"], "T")]),
    pure("log2", T_T),
    pure("log10", T_T),
    pure("logb", T_T),
    pure("sqrt", T_T),
    pure("inversesqrt", T_T),
    pure("cbrt", T_T),
    pure("radians", T_T),
    pure("degrees", T_T),
    pure("hypot", &[o(&["float", "float"], "float"), o(&["float", "float", "float"], "float")]),
    pure("erf", F_F),
    pure("erfc", F_F),
    // `sincos(x, out s, out c)`
    impure("sincos", &[o(&["T", "out T", "out T"], "void")]),
    // --- math: rounding, sign, ranges ---
    pure("abs", I_I_T_T),
    pure("fabs", I_I_T_T),
    pure("sign", I_I_T_T),
    pure("floor", T_T),
    pure("ceil", T_T),
    pure("round", T_T),
    pure("trunc", T_T),
    // C's fmod (sign of a), 0 when b == 0.
    pure("fmod", &[o(&["int", "int"], "int"), o(&["T", "T"], "T"), o(&["T", "float"], "T")]),
    // stdosl.h: a - b * floor(a / b) with safe division, so mod(a, 0) = a.
    pure("mod", &[o(&["int", "int"], "int"), o(&["T", "T"], "T"), o(&["T", "float"], "T")]),
    pure("min", &[o(&["int", "int"], "int"), o(&["T", "T"], "T")]),
    pure("max", &[o(&["int", "int"], "int"), o(&["T", "T"], "T")]),
    pure("clamp", &[o(&["int", "int", "int"], "int"), o(&["T", "T", "T"], "T")]),
    pure("mix", &[o(&["T", "T", "T"], "T"), o(&["T", "T", "float"], "T")]),
    // `select(a, b, cond)`: cond != 0 ? b : a, component-wise for triples.
    pure("select", &[o(&["int", "int", "int"], "int"), o(&["T", "T", "int"], "T"), o(&["T", "T", "T"], "T")]),
    pure("step", &[o(&["T", "T"], "T"), o(&["float", "T"], "T")]),
    pure("smoothstep", &[o(&["T", "T", "T"], "T"), o(&["float", "float", "T"], "T")]),
    pure("linearstep", &[o(&["T", "T", "T"], "T"), o(&["float", "float", "T"], "T")]),
    pure("smooth_linearstep", &[o(&["T", "T", "T", "T"], "T"), o(&["float", "float", "T", "float"], "T")]),
    pure("isnan", F_I),
    pure("isinf", F_I),
    pure("isfinite", F_I),
    // --- geometry ---
    pure("dot", &[o(&["vector", "vector"], "float")]),
    pure("cross", &[o(&["vector", "vector"], "vector")]),
    pure("length", &[o(&["vector"], "float")]),
    // distance(a, b); distance(a, b, q): from q to the segment a-b.
    pure("distance", &[o(&["point", "point"], "float"), o(&["point", "point", "point"], "float")]),
    pure("normalize", &[o(&["vector"], "vector"), o(&["normal"], "normal")]),
    pure("faceforward", &[o(&["normal", "vector", "normal"], "normal"), o(&["normal", "vector"], "normal")]),
    pure("reflect", &[o(&["vector", "normal"], "vector")]),
    pure("refract", &[o(&["vector", "normal", "float"], "vector")]),
    // fresnel(I, N, eta, out Kr, out Kt [, out R, out T]): OSL's dielectric
    // Fresnel terms and the reflected and refracted directions.
    impure(
        "fresnel",
        &[
            o(&["vector", "normal", "float", "out float", "out float", "out vector", "out vector"], "void"),
            o(&["vector", "normal", "float", "out float", "out float"], "void"),
        ],
    ),
    // rotate(p, angle, a, b): about the axis through a and b;
    // rotate(p, angle, axis): about an axis through the origin.
    pure(
        "rotate",
        &[o(&["point", "float", "point", "point"], "point"), o(&["point", "float", "vector"], "point")],
    ),
    impure("transform", TRANSFORM),
    // transformu("units", x) / transformu("from", "to", x): length units.
    impure("transformu", &[o(&["string", "float"], "float"), o(&["string", "string", "float"], "float")]),
    pure("determinant", &[o(&["matrix"], "float")]),
    pure("transpose", &[o(&["matrix"], "matrix")]),
    pure("inverse", &[o(&["matrix"], "matrix")]),
    // getmatrix(from, to, out M): 1 if both spaces are known, else 0 and M
    // is the identity. `matrix(from, to)` lowers to it.
    impure("getmatrix", &[o(&["string", "string", "out matrix"], "int")]),
    // --- color ---
    pure("luminance", &[o(&["color"], "float")]),
    // Planckian radiator at temperature T (Kelvin), OSL's normalization.
    pure("blackbody", &[o(&["float"], "color")]),
    // The visible colour of a wavelength in nm.
    pure("wavelength_color", &[o(&["float"], "color")]),
    // Color space conversions: "rgb" "RGB" "hsv" "hsl" "YIQ" "XYZ" "xyY"
    // (pure: the spaces are fixed, not renderer state).
    pure("transformc", &[o(&["string", "color"], "color"), o(&["string", "string", "color"], "color")]),
    // --- patterns ---
    pure("noise", NOISE_NAMED),
    pure("snoise", NOISE),
    pure("pnoise", PNOISE),
    pure("psnoise", PNOISE),
    pure("cellnoise", NOISE),
    pure("hashnoise", NOISE),
    // --- derivatives (OSL's), expanded by `nimbus_lang_transform::deriv` at the end of
    // checking, so no later phase sees them ---
    pure("Dx", T_T),
    pure("Dy", T_T),
    pure("Dz", T_T),
    pure("filterwidth", &[o(&["float"], "float"), o(&["point"], "vector"), o(&["vector"], "vector")]),
    pure("area", &[o(&["point"], "float")]),
    pure("calculatenormal", &[o(&["point"], "normal")]),
    // The directional derivatives of the noises, which `nimbus_lang_transform::deriv`
    // emits: `__dnoise(args..., d_args...)` is the derivative of
    // `noise(args...)` along `d_args` (one per non-string argument; the
    // periods' are ignored). Not for shader code.
    pure("__dnoise", &[o(&["?..."], "T")]),
    pure("__dsnoise", &[o(&["?..."], "T")]),
    pure("__dpnoise", &[o(&["?..."], "T")]),
    pure("__dpsnoise", &[o(&["?..."], "T")]),
    pure("spline", SPLINE),
    pure("splineinverse", SPLINEINVERSE),
    // --- strings ---
    pure("concat", &[o(&["string..."], "string")]),
    pure("strlen", &[o(&["string"], "int")]),
    pure("startswith", &[o(&["string", "string"], "int")]),
    pure("endswith", &[o(&["string", "string"], "int")]),
    pure("substr", &[o(&["string", "int", "int"], "string"), o(&["string", "int"], "string")]),
    pure("stoi", &[o(&["string"], "int")]),
    pure("stof", &[o(&["string"], "float")]),
    pure(
        "hash",
        &[
            o(&["string"], "int"),
            o(&["int"], "int"),
            o(&["float"], "int"),
            o(&["float", "float"], "int"),
            o(&["point"], "int"),
            o(&["point", "float"], "int"),
        ],
    ),
    pure("format", &[o(&["string", "?..."], "string")]),
    // --- fields, attributes, messages to the log ---
    // texture3d(fieldname, p): the field sampled at p (world space), 0 if
    // there is no such field; texture3d(fieldname, p, default): `default`
    // if there is no such field.
    impure(
        "texture3d",
        &[
            o(&["string", "point"], "float"),
            o(&["string", "point"], "color"),
            o(&["string", "point"], "vector"),
            o(&["string", "point", "T"], "T"),
        ],
    ),
    // getattribute(name, out value), getattribute(object, name, out value):
    // 1 if found (and the type matches), else 0 with the value unchanged.
    impure("getattribute", &[o(&["string", "out ?"], "int"), o(&["string", "string", "out ?"], "int")]),
    impure("printf", &[o(&["string", "?..."], "void")]),
    impure("warning", &[o(&["string", "?..."], "void")]),
    impure("error", &[o(&["string", "?..."], "void")]),
    // isconnected(param): 1 if the parameter is connected, 2 if it is an
    // output connected downstream; folded when the group is linked.
    impure("isconnected", &[o(&["?"], "int")]),
    pure("arraylength", &[o(&["?"], "int")]),
];

#[cfg(test)]
mod tests {
    use super::*;

    const TYPES: &[&str] =
        &["int", "float", "color", "point", "vector", "normal", "matrix", "string", "void", "T", "?"];

    fn well_formed(pattern: &str, is_ret: bool) -> bool {
        let p = pattern.strip_prefix("out ").unwrap_or(pattern);
        let p = p.strip_suffix("...").unwrap_or(p);
        let p = p.strip_suffix("[]").unwrap_or(p);
        TYPES.contains(&p) && (!is_ret || (p == pattern && p != "?"))
    }

    #[test]
    fn every_signature_is_well_formed_and_names_are_unique() {
        let mut names: Vec<&str> = TABLE.iter().map(|b| b.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), TABLE.len(), "duplicate builtin names");
        for b in TABLE {
            assert!(!b.overloads.is_empty(), "{} has no overloads", b.name);
            for ov in b.overloads {
                assert!(well_formed(ov.ret, true), "{}: bad result {}", b.name, ov.ret);
                for (i, p) in ov.params.iter().enumerate() {
                    assert!(well_formed(p, false), "{}: bad param {p}", b.name);
                    if p.ends_with("...") {
                        assert_eq!(i + 1, ov.params.len(), "{}: variadic must be last", b.name);
                    }
                }
                if ov.has_output() {
                    assert_eq!(b.purity, Purity::Impure, "{} has outputs but is pure", b.name);
                }
            }
        }
    }

    #[test]
    fn unsupported_and_closures_do_not_shadow_builtins() {
        for (n, _) in UNSUPPORTED {
            assert!(lookup(n).is_none(), "{n} is both supported and unsupported");
        }
        for (n, _, _) in CLOSURES {
            assert!(lookup(n).is_none(), "{n} is both a closure and a builtin");
        }
        for q in RENDERER_QUERIES {
            let n = q.name;
            assert!(lookup(n).is_none() && unsupported(n).is_none(), "{n} is a query and something else");
            assert!(!CLOSURES.iter().any(|c| c.0 == n), "{n} is a query and a closure");
            assert!(matches!(q.ret, "int" | "float"), "{n}: a query answers an int or a float");
        }
        assert!(unsupported("trace").is_some());
        assert_eq!(
            BuiltinRef { builtin: lookup("mix").unwrap(), overload: 1 }.signature().params[2],
            "float"
        );
    }
}
