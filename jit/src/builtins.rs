//! The JIT side of the builtin library: how each builtin is lowered, and the
//! `extern "C"` shims generated code calls.
//!
//! [`lookup`] maps a builtin *name* (from `nimbus_lang::builtins::TABLE`,
//! which the checker resolves calls against) to a [`How`]: a few operations
//! are Cranelift instructions (`sqrt`, `floor`, `fabs`, `min`, ...), the
//! component-wise rest call a scalar shim. Builtins that are not
//! component-wise (noise, splines, colour, geometry, matrices, strings)
//! call the typed shims of [`crate::direct`] (see `lower/direct.rs`);
//! `printf`/`warning`/`error` call [`crate::message::nimbus_message`]. A pure
//! builtin with none of these would call the slow generic shim
//! [`nimbus_generic`] (no library shader does; see the section comment
//! above [`GenericCall`]). Triple-valued calls are lowered component by
//! component; a float argument of a triple call is used for every
//! component (OSL's `mix(color, color, float)`).
//!
//! [`shims`] is the one symbol table: the JIT registers every entry with the
//! `JITBuilder`, and the lowering refuses to import a symbol that is not in
//! it. That matters because cranelift-jit *panics* inside
//! `finalize_definitions` on an unknown import; checking first turns that
//! into a [`crate::JitError`].
//!
//! Numerics follow OSL's published definitions (its `opmath`/OIIO `fmath`
//! "safe" functions): `sqrt` of a negative is 0, `inversesqrt` of a
//! non-positive is 0, `log` clamps its argument to `FLT_MIN`, `pow` follows
//! `safe_pow`, `asin`/`acos` clamp to [-1, 1], `fmod(x, 0)` is 0, `round`
//! rounds half away from zero. Where `nimbus_lang::library::math` has the
//! function, the shim calls it, so the interpreter and the JIT share one
//! implementation.
//!
//! Imports `abi`, `direct` and `message` of the crate; never the lowering.

use nimbus_lang::closure::ClosureValue;
use nimbus_lang::interp::{Value as IValue, call_pure_builtin};
use nimbus_lang::library::math;
use nimbus_lang::types::{BaseType, Type};

/// How a builtin is lowered.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum How {
    /// An inline instruction sequence (see `lower/math.rs`), component-wise.
    Inline(Inline),
    /// A scalar shim `extern "C" fn(f32, ...) -> f32` of this many
    /// arguments, applied component-wise.
    Shim(&'static str, u8),
}

/// Builtins lowered to Cranelift instructions.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Inline {
    Sqrt,
    InverseSqrt,
    Floor,
    Ceil,
    Trunc,
    Abs,
    /// `sign`: only the int form is inline (the float form calls the
    /// library's shim).
    Sign,
    /// `min`, `max`, `clamp` (int and float forms): the float forms are
    /// Rust's `f32::min`/`max` as the interpreter's x86-64 build computes
    /// them (a NaN operand is ignored; on equal operands, `+0`/`-0`, the
    /// first is returned), and `clamp(x, lo, hi) = max(min(x, hi), lo)`
    /// (`math::clamp`).
    Min,
    Max,
    Clamp,
    /// `mix`, `step`, `smoothstep`, `linearstep`: `math::mix` & co. as
    /// Cranelift instructions, the same IEEE operations in the same order
    /// (no contraction into FMA, which rustc does not do either).
    Mix,
    Step,
    Smoothstep,
    Linearstep,
    Radians,
    Degrees,
    Dot,
    Cross,
    Length,
    Distance,
    Normalize,
    Luminance,
}

/// The lowering of builtin `name` with `arity` arguments, if the JIT has one.
pub fn lookup(name: &str, arity: usize) -> Option<How> {
    use Inline::*;
    let (how, n) = match name {
        "sqrt" => (How::Inline(Sqrt), 1),
        "inversesqrt" => (How::Inline(InverseSqrt), 1),
        "floor" => (How::Inline(Floor), 1),
        "ceil" => (How::Inline(Ceil), 1),
        "trunc" => (How::Inline(Trunc), 1),
        "abs" | "fabs" => (How::Inline(Abs), 1),
        "radians" => (How::Inline(Radians), 1),
        "degrees" => (How::Inline(Degrees), 1),
        "dot" => (How::Inline(Dot), 2),
        "cross" => (How::Inline(Cross), 2),
        "length" => (How::Inline(Length), 1),
        "distance" => (How::Inline(Distance), 2),
        "normalize" => (How::Inline(Normalize), 1),
        "luminance" => (How::Inline(Luminance), 1),
        "min" => (How::Inline(Min), 2),
        "max" => (How::Inline(Max), 2),
        "clamp" => (How::Inline(Clamp), 3),
        "mix" => (How::Inline(Mix), 3),
        "step" => (How::Inline(Step), 2),
        "smoothstep" => (How::Inline(Smoothstep), 3),
        "linearstep" => (How::Inline(Linearstep), 3),
        _ => {
            let (sym, n) = SCALAR_SHIMS
                .iter()
                .find(|(builtin, _, n)| *builtin == name && *n as usize == arity)
                .map(|(_, s, n)| (*s, *n))?;
            (How::Shim(sym, n), n as usize)
        }
    };
    (n == arity).then_some(how)
}

/// Builtin name, shim symbol, arity.
const SCALAR_SHIMS: &[(&str, &str, u8)] = &[
    ("sin", "nimbus_sin", 1),
    ("cos", "nimbus_cos", 1),
    ("tan", "nimbus_tan", 1),
    ("asin", "nimbus_asin", 1),
    ("acos", "nimbus_acos", 1),
    ("atan", "nimbus_atan", 1),
    ("sinh", "nimbus_sinh", 1),
    ("cosh", "nimbus_cosh", 1),
    ("tanh", "nimbus_tanh", 1),
    ("exp", "nimbus_exp", 1),
    ("exp2", "nimbus_exp2", 1),
    ("expm1", "nimbus_expm1", 1),
    ("log", "nimbus_log", 1),
    ("log2", "nimbus_log2", 1),
    ("log10", "nimbus_log10", 1),
    ("cbrt", "nimbus_cbrt", 1),
    ("round", "nimbus_round", 1),
    ("sign", "nimbus_sign", 1),
    ("atan2", "nimbus_atan2", 2),
    ("pow", "nimbus_pow", 2),
    ("fmod", "nimbus_fmod", 2),
    ("hypot", "nimbus_hypot", 2),
    ("erf", "nimbus_erf", 1),
    ("erfc", "nimbus_erfc", 1),
    ("logb", "nimbus_logb", 1),
    ("log", "nimbus_log_base", 2),
    ("mod", "nimbus_mod", 2),
    ("hypot", "nimbus_hypot3", 3),
    ("smooth_linearstep", "nimbus_smooth_linearstep", 4),
];

/// Shim argument/result kinds, for building Cranelift signatures.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum ShimTy {
    F32,
    I32,
    Ptr,
}

/// One shim symbol: name, address, parameters, result.
pub struct Shim {
    pub name: &'static str,
    pub addr: *const u8,
    pub params: &'static [ShimTy],
    pub ret: Option<ShimTy>,
}

use crate::abi::ARG_STRIDE;
#[allow(clippy::wildcard_imports)]
use crate::direct::*;
use crate::message::nimbus_message;
use ShimTy::{F32, I32, Ptr};

macro_rules! shims {
    ($( $name:ident ( $($p:ident),* ) $(-> $r:ident)? ),* $(,)?) => {
        /// Every symbol generated code may import (see the module docs).
        pub fn shims() -> Vec<Shim> {
            vec![$( Shim {
                name: stringify!($name),
                addr: $name as *const u8,
                params: &[$($p),*],
                ret: shims!(@ret $($r)?),
            } ),*]
        }

        /// The shim named `name`, if it exists (no allocation: the JIT
        /// resolves imports through this on every compilation).
        pub fn shim(name: &str) -> Option<Shim> {
            match name {
                $( stringify!($name) => Some(Shim {
                    name: stringify!($name),
                    addr: $name as *const u8,
                    params: &[$($p),*],
                    ret: shims!(@ret $($r)?),
                }), )*
                _ => None,
            }
        }
    };
    (@ret) => { None };
    (@ret $r:ident) => { Some($r) };
}

shims! {
    nimbus_sin(F32) -> F32,
    nimbus_cos(F32) -> F32,
    nimbus_tan(F32) -> F32,
    nimbus_asin(F32) -> F32,
    nimbus_acos(F32) -> F32,
    nimbus_atan(F32) -> F32,
    nimbus_sinh(F32) -> F32,
    nimbus_cosh(F32) -> F32,
    nimbus_tanh(F32) -> F32,
    nimbus_exp(F32) -> F32,
    nimbus_exp2(F32) -> F32,
    nimbus_expm1(F32) -> F32,
    nimbus_log(F32) -> F32,
    nimbus_log2(F32) -> F32,
    nimbus_log10(F32) -> F32,
    nimbus_cbrt(F32) -> F32,
    nimbus_round(F32) -> F32,
    nimbus_sign(F32) -> F32,
    nimbus_atan2(F32, F32) -> F32,
    nimbus_pow(F32, F32) -> F32,
    nimbus_fmod(F32, F32) -> F32,
    nimbus_hypot(F32, F32) -> F32,
    nimbus_matrix_mul(Ptr, Ptr, Ptr),
    nimbus_matrix_div(Ptr, Ptr, Ptr),
    nimbus_closure_scale(Ptr, Ptr, F32, F32, F32),
    nimbus_closure_add(Ptr, Ptr, Ptr),
    nimbus_generic(Ptr, Ptr, Ptr),
    nimbus_sincos(F32, Ptr, Ptr),
    nimbus_count_nonfinite(Ptr, Ptr, Ptr),
    nimbus_message(Ptr, Ptr, Ptr),
    nimbus_noise_kind(Ptr, I32) -> I32,
    nimbus_spline_basis(Ptr, I32) -> I32,
    nimbus_color_space(Ptr, I32) -> I32,
    nimbus_strlen(Ptr, I32) -> I32,
    nimbus_startswith(Ptr, I32, I32) -> I32,
    nimbus_endswith(Ptr, I32, I32) -> I32,
    nimbus_noise1(I32, F32) -> F32,
    nimbus_noise2(I32, F32, F32) -> F32,
    nimbus_noise3(I32, F32, F32, F32) -> F32,
    nimbus_noise4(I32, F32, F32, F32, F32) -> F32,
    nimbus_pnoise1(I32, F32, F32) -> F32,
    nimbus_pnoise2(I32, F32, F32, F32, F32) -> F32,
    nimbus_pnoise3(I32, F32, F32, F32, F32, F32, F32) -> F32,
    nimbus_pnoise4(I32, F32, F32, F32, F32, F32, F32, F32, F32) -> F32,
    nimbus_vnoise1(Ptr, I32, F32),
    nimbus_vnoise2(Ptr, I32, F32, F32),
    nimbus_vnoise3(Ptr, I32, F32, F32, F32),
    nimbus_vnoise4(Ptr, I32, F32, F32, F32, F32),
    nimbus_vpnoise1(Ptr, I32, F32, F32),
    nimbus_vpnoise2(Ptr, I32, F32, F32, F32, F32),
    nimbus_vpnoise3(Ptr, I32, F32, F32, F32, F32, F32, F32),
    nimbus_vpnoise4(Ptr, I32, F32, F32, F32, F32, F32, F32, F32, F32),
    nimbus_dnoise(Ptr, I32, I32, Ptr, Ptr, Ptr),
    nimbus_perlin3(F32, F32, F32) -> F32,
    nimbus_uperlin3(F32, F32, F32) -> F32,
    nimbus_perlin4(F32, F32, F32, F32) -> F32,
    nimbus_uperlin4(F32, F32, F32, F32) -> F32,
    nimbus_spline(I32, F32, Ptr, I32) -> F32,
    nimbus_spline3(Ptr, I32, F32, Ptr, I32),
    nimbus_splineinverse(I32, F32, Ptr, I32) -> F32,
    nimbus_blackbody(Ptr, F32),
    nimbus_wavelength_color(Ptr, F32),
    nimbus_transformc(Ptr, I32, I32, F32, F32, F32),
    nimbus_erf(F32) -> F32,
    nimbus_erfc(F32) -> F32,
    nimbus_logb(F32) -> F32,
    nimbus_log_base(F32, F32) -> F32,
    nimbus_mod(F32, F32) -> F32,
    nimbus_hypot3(F32, F32, F32) -> F32,
    nimbus_smooth_linearstep(F32, F32, F32, F32) -> F32,
    nimbus_fmod_i(I32, I32) -> I32,
    nimbus_mod_i(I32, I32) -> I32,
    nimbus_hash_i(I32) -> I32,
    nimbus_hash1(F32) -> I32,
    nimbus_hash2(F32, F32) -> I32,
    nimbus_hash3(F32, F32, F32) -> I32,
    nimbus_hash4(F32, F32, F32, F32) -> I32,
    nimbus_faceforward(Ptr, Ptr),
    nimbus_reflect(Ptr, Ptr),
    nimbus_refract(Ptr, Ptr, F32),
    nimbus_rotate(Ptr, Ptr, F32),
    nimbus_distance_segment(Ptr) -> F32,
    nimbus_determinant(Ptr) -> F32,
    nimbus_inverse(Ptr, Ptr),
    nimbus_transpose(Ptr, Ptr),
    nimbus_transform(Ptr, Ptr, I32, F32, F32, F32),
}

// ---------------------------------------------------------------------------
// Scalar math (OSL's safe definitions; see the module docs)

pub extern "C" fn nimbus_sin(x: f32) -> f32 {
    x.sin()
}
pub extern "C" fn nimbus_cos(x: f32) -> f32 {
    x.cos()
}
pub extern "C" fn nimbus_tan(x: f32) -> f32 {
    x.tan()
}
pub extern "C" fn nimbus_asin(x: f32) -> f32 {
    math::asin(x)
}
pub extern "C" fn nimbus_acos(x: f32) -> f32 {
    math::acos(x)
}
pub extern "C" fn nimbus_atan(x: f32) -> f32 {
    x.atan()
}
pub extern "C" fn nimbus_sinh(x: f32) -> f32 {
    x.sinh()
}
pub extern "C" fn nimbus_cosh(x: f32) -> f32 {
    x.cosh()
}
pub extern "C" fn nimbus_tanh(x: f32) -> f32 {
    x.tanh()
}
pub extern "C" fn nimbus_exp(x: f32) -> f32 {
    x.exp()
}
pub extern "C" fn nimbus_exp2(x: f32) -> f32 {
    x.exp2()
}
pub extern "C" fn nimbus_expm1(x: f32) -> f32 {
    x.exp_m1()
}
pub extern "C" fn nimbus_log(x: f32) -> f32 {
    math::log(x)
}
pub extern "C" fn nimbus_log2(x: f32) -> f32 {
    math::log2(x)
}
pub extern "C" fn nimbus_log10(x: f32) -> f32 {
    math::log10(x)
}
pub extern "C" fn nimbus_cbrt(x: f32) -> f32 {
    x.cbrt()
}
pub extern "C" fn nimbus_round(x: f32) -> f32 {
    math::round(x)
}
pub extern "C" fn nimbus_sign(x: f32) -> f32 {
    math::sign(x)
}
pub extern "C" fn nimbus_atan2(y: f32, x: f32) -> f32 {
    y.atan2(x)
}
/// OIIO `safe_pow`: `pow(x, 0) = 1`, `pow(0, y) = 0`, a negative base
/// with a non-integer exponent gives 0 (instead of NaN).
pub extern "C" fn nimbus_pow(x: f32, y: f32) -> f32 {
    math::pow(x, y)
}
/// OSL `safe_fmod`: C `fmod`, with `fmod(x, 0) = 0`.
pub extern "C" fn nimbus_fmod(x: f32, y: f32) -> f32 {
    math::fmod(x, y)
}
pub extern "C" fn nimbus_hypot(x: f32, y: f32) -> f32 {
    math::hypot(x, y)
}

// ---------------------------------------------------------------------------
// Matrices (row-major 4x4, OSL's row-vector convention)

/// # Safety
/// `out`, `a` and `b` point to 16 readable (`out`: writable) `f32`s.
pub unsafe extern "C" fn nimbus_matrix_mul(out: *mut f32, a: *const f32, b: *const f32) {
    // SAFETY: the caller (generated code) passes three 64-byte stack slots.
    unsafe {
        let r = math::mat_mul(&*(a as *const [f32; 16]), &*(b as *const [f32; 16]));
        *(out as *mut [f32; 16]) = r;
    }
}

/// `a / b = a * inverse(b)` (OSL's matrix division).
///
/// # Safety
/// As [`nimbus_matrix_mul`].
pub unsafe extern "C" fn nimbus_matrix_div(out: *mut f32, a: *const f32, b: *const f32) {
    // SAFETY: as in `nimbus_matrix_mul`.
    unsafe {
        let r = math::mat_div(&*(a as *const [f32; 16]), &*(b as *const [f32; 16]));
        *(out as *mut [f32; 16]) = r;
    }
}

// ---------------------------------------------------------------------------
// Closures: thin wrappers over `ClosureValue`'s methods, so the interpreter
// and the JIT compute closures with the same code. Only the general path
// uses them (closures in memory, sums whose lobes merge at run time);
// closures of static shape are inline arithmetic (`lower/shape.rs`).

/// `c * color(w0, w1, w2)`; `out` may equal `c`.
///
/// # Safety
/// `out` points to a writable `ClosureValue`, `c` to a valid one.
pub unsafe extern "C" fn nimbus_closure_scale(
    out: *mut ClosureValue,
    c: *const ClosureValue,
    w0: f32,
    w1: f32,
    w2: f32,
) {
    // SAFETY: see the function docs; the read completes before the write.
    unsafe {
        let r = sanitize(*c).scaled([w0, w1, w2]);
        out.write(r)
    }
}
/// `a + b`; `out` may equal `a` or `b`.
///
/// # Safety
/// `out` points to a writable `ClosureValue`, `a` and `b` to valid ones.
pub unsafe extern "C" fn nimbus_closure_add(
    out: *mut ClosureValue,
    a: *const ClosureValue,
    b: *const ClosureValue,
) {
    // SAFETY: see the function docs; the reads complete before the write.
    unsafe {
        let r = sanitize(*a).added(&sanitize(*b));
        out.write(r)
    }
}

/// Closure values only come from these shims, but a `lobe_count` out of
/// range would index out of bounds in `ClosureValue`'s methods: clamp it so
/// no bit pattern can make a shim panic across the C ABI.
fn sanitize(mut c: ClosureValue) -> ClosureValue {
    c.lobe_count = c.lobe_count.min(nimbus_lang::closure::MAX_LOBES as u32);
    c
}

// ---------------------------------------------------------------------------
// Generic builtins: the fallback for a pure builtin with neither an inline
// lowering, a scalar shim, nor a typed shim in `crate::direct`. Today no
// builtin the interpreter implements takes this path (the tests assert
// `CompiledShader::generic_builtins` is empty for every library shader and
// every builtin form); it stays so that a builtin added to the table works
// in the JIT, slowly, before it gets a typed shim. It allocates `Value`s
// and dispatches by name on every call: never use it for a hot builtin.
// A call is `nimbus_generic` with a `GenericCall` descriptor built at
// compile time.
// The shim rebuilds the interpreter's argument values and calls
// `interp::call_pure_builtin`, the interpreter's own dispatch, so the two
// agree bit for bit by construction (the numerics live in
// `nimbus_lang::library`). Constant string arguments (noise kinds, spline
// bases, space names) are resolved at compile time into the descriptor.

/// One argument of a generic builtin call.
#[derive(Clone, Debug, PartialEq)]
pub enum ArgSpec {
    Int,
    Float,
    Triple,
    /// Stored as a pointer to 16 row-major `f32`s.
    Matrix,
    /// A compile-time constant string; nothing is stored in the buffer.
    Str(String),
    /// Stored as a pointer to `n` consecutive elements of this kind
    /// (`Int`, `Float` or `Triple`).
    Array(Box<ArgSpec>, u32),
}

impl ArgSpec {
    /// The spec of a non-string argument of type `ty`, if supported.
    pub fn of(ty: Type) -> Option<ArgSpec> {
        let elem = match ty.base {
            BaseType::Int => ArgSpec::Int,
            BaseType::Float => ArgSpec::Float,
            BaseType::Color | BaseType::Point | BaseType::Vector | BaseType::Normal => ArgSpec::Triple,
            BaseType::Matrix if ty.array.is_none() => ArgSpec::Matrix,
            _ => return None,
        };
        Some(match ty.array {
            Some(n) => ArgSpec::Array(Box::new(elem), n),
            None => elem,
        })
    }

    fn zero(&self) -> IValue {
        match self {
            ArgSpec::Int => IValue::Int(0),
            ArgSpec::Float => IValue::Float(0.0),
            ArgSpec::Triple => IValue::Triple([0.0; 3]),
            ArgSpec::Matrix => IValue::Matrix([0.0; 16]),
            ArgSpec::Str(s) => IValue::String(s.clone()),
            ArgSpec::Array(e, n) => IValue::Aggregate((0..*n).map(|_| e.zero()).collect()),
        }
    }

    /// Reads one element of this (non-array, non-string) kind at `p`.
    ///
    /// # Safety
    /// `p` points to a readable value of this kind.
    unsafe fn read_elem(&self, p: *const u8) -> IValue {
        // SAFETY: see the function docs; values are 4-byte aligned, read
        // unaligned anyway so no layout assumption is needed.
        unsafe {
            match self {
                ArgSpec::Int => IValue::Int((p as *const i32).read_unaligned()),
                ArgSpec::Float => IValue::Float((p as *const f32).read_unaligned()),
                ArgSpec::Triple => IValue::Triple((p as *const [f32; 3]).read_unaligned()),
                ArgSpec::Matrix => IValue::Matrix((p as *const [f32; 16]).read_unaligned()),
                ArgSpec::Str(s) => IValue::String(s.clone()),
                ArgSpec::Array(..) => IValue::Aggregate(Vec::new()),
            }
        }
    }

    fn elem_size(&self) -> usize {
        match self {
            ArgSpec::Int | ArgSpec::Float => 4,
            ArgSpec::Triple => 12,
            _ => 64,
        }
    }
}

/// The compile-time descriptor of one generic builtin call site. Owned by
/// the compiled shader (boxed, so its address is stable for as long as the
/// code that embeds it exists).
#[derive(Debug)]
pub struct GenericCall {
    pub name: &'static str,
    pub args: Vec<ArgSpec>,
    pub result: Type,
}

impl GenericCall {
    /// A descriptor for `name(args) -> result`. The call is tried once on
    /// zero values: which overload applies, and whether a constant string
    /// (a noise kind, a spline basis, a space name) is known, depend only
    /// on the types and the constants, so an error here is the error the
    /// interpreter would raise at run time, reported at compile time.
    pub fn new(name: &'static str, args: Vec<ArgSpec>, result: Type) -> Result<GenericCall, String> {
        let call = GenericCall { name, args, result };
        if Self::result_size(result).is_none() {
            return Err(format!("builtin `{name}` returning {result}"));
        }
        let zeros: Vec<IValue> = call.args.iter().map(ArgSpec::zero).collect();
        let v = call_pure_builtin(name, &zeros, result)?;
        if !call.result_fits(&v) {
            return Err(format!("builtin `{name}` gives a {} for a {result} result", v.kind_name()));
        }
        Ok(call)
    }

    /// Bytes of the result buffer, for the result kinds the JIT supports.
    pub fn result_size(result: Type) -> Option<u32> {
        if result.array.is_some() {
            return None;
        }
        Some(match result.base {
            BaseType::Int | BaseType::Float => 4,
            BaseType::Color | BaseType::Point | BaseType::Vector | BaseType::Normal => 12,
            BaseType::Matrix => 64,
            _ => return None,
        })
    }

    fn result_fits(&self, v: &IValue) -> bool {
        matches!(
            (self.result.base, v),
            (BaseType::Int, IValue::Int(_))
                | (BaseType::Float, IValue::Float(_))
                | (BaseType::Matrix, IValue::Matrix(_))
                | (
                    BaseType::Color | BaseType::Point | BaseType::Vector | BaseType::Normal,
                    IValue::Triple(_)
                )
        )
    }

    /// The argument values stored in `buf` (see [`ARG_STRIDE`]).
    ///
    /// # Safety
    /// `buf` holds one entry per argument as the lowering writes them, and
    /// every stored pointer points to storage of the argument's type.
    pub unsafe fn read_args(&self, buf: *const u8) -> Vec<IValue> {
        let mut out = Vec::with_capacity(self.args.len());
        for (i, a) in self.args.iter().enumerate() {
            // SAFETY: see the function docs.
            unsafe {
                let entry = buf.add(i * ARG_STRIDE as usize);
                let v = match a {
                    ArgSpec::Int | ArgSpec::Float | ArgSpec::Triple | ArgSpec::Str(_) => a.read_elem(entry),
                    ArgSpec::Matrix => a.read_elem((entry as *const *const u8).read_unaligned()),
                    ArgSpec::Array(e, n) => {
                        let base = (entry as *const *const u8).read_unaligned();
                        IValue::Aggregate(
                            (0..*n as usize).map(|k| e.read_elem(base.add(k * e.elem_size()))).collect(),
                        )
                    }
                };
                out.push(v);
            }
        }
        out
    }
}

/// Evaluates the generic builtin `desc` on the arguments in `args`, writing
/// the result to `out`. An error (which [`GenericCall::new`] rules out for
/// well-typed calls) writes zeros rather than unwinding across the C ABI.
///
/// # Safety
/// `desc` is a live [`GenericCall`]; `args` is laid out as
/// [`GenericCall::read_args`] requires; `out` has
/// [`GenericCall::result_size`] writable bytes.
pub unsafe extern "C" fn nimbus_generic(desc: *const GenericCall, args: *const u8, out: *mut u8) {
    // SAFETY: see the function docs.
    unsafe {
        let desc = &*desc;
        let vals = desc.read_args(args);
        let size = GenericCall::result_size(desc.result).unwrap_or(0) as usize;
        let r = call_pure_builtin(desc.name, &vals, desc.result).ok().filter(|v| desc.result_fits(v));
        match r {
            Some(IValue::Int(i)) => (out as *mut i32).write_unaligned(i),
            Some(IValue::Float(x)) => (out as *mut f32).write_unaligned(x),
            Some(IValue::Triple(t)) => (out as *mut [f32; 3]).write_unaligned(t),
            Some(IValue::Matrix(m)) => (out as *mut [f32; 16]).write_unaligned(m),
            _ => std::ptr::write_bytes(out, 0, size),
        }
    }
}

/// `sincos(x, output s, output c)` for floats, as the interpreter: `sin`
/// and `cos` of the scalar math table.
///
/// # Safety
/// `s` and `c` point to writable `f32`s.
pub unsafe extern "C" fn nimbus_sincos(x: f32, s: *mut f32, c: *mut f32) {
    // SAFETY: see the function docs.
    unsafe {
        s.write_unaligned(nimbus_sin(x));
        c.write_unaligned(nimbus_cos(x));
    }
}

/// Adds the number of NaN or infinite values among the `n` floats at `xs`
/// to `ctx.nonfinite_results` (the shader epilogue's rare path).
///
/// # Safety
/// `ctx` is the evaluation's live `ExecContext`; `xs` points to `n`
/// readable `f32`s.
pub unsafe extern "C" fn nimbus_count_nonfinite(ctx: *mut crate::abi::ExecContext, xs: *const f32, n: usize) {
    // SAFETY: see the function docs.
    unsafe {
        let xs = std::slice::from_raw_parts(xs, n);
        (*ctx).nonfinite_results += xs.iter().filter(|x| !x.is_finite()).count() as u64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scalar_shim_is_registered_with_its_arity() {
        for (name, sym, n) in SCALAR_SHIMS {
            let s = shim(sym).unwrap_or_else(|| panic!("{sym} for {name} is not in the shim table"));
            assert_eq!(s.params.len(), *n as usize, "{sym}");
            assert!(s.params.iter().all(|p| *p == ShimTy::F32));
            assert_eq!(s.ret, Some(ShimTy::F32));
            assert_eq!(lookup(name, *n as usize), Some(How::Shim(sym, *n)));
            // Another arity is another overload with its own shim, or none.
            let more = SCALAR_SHIMS.iter().find(|(b, _, m)| b == name && *m == n + 1);
            assert_eq!(lookup(name, *n as usize + 1), more.map(|(_, s, m)| How::Shim(s, *m)));
        }
    }

    #[test]
    fn safe_math_edges() {
        assert_eq!(nimbus_pow(-2.0, 0.5), 0.0);
        assert_eq!(nimbus_pow(-2.0, 3.0), -8.0);
        assert_eq!(nimbus_pow(0.0, -1.0), 0.0);
        assert_eq!(nimbus_pow(f32::NAN, 0.0), 1.0);
        assert_eq!(nimbus_fmod(5.5, 0.0), 0.0);
        assert_eq!(nimbus_fmod(-5.5, 2.0), -1.5);
        assert_eq!(nimbus_log(0.0), f32::MIN_POSITIVE.ln());
        assert!(nimbus_log(f32::NAN).is_nan());
        assert_eq!(nimbus_acos(2.0), 0.0);
        assert_eq!(nimbus_round(-2.5), -3.0);
    }
}
