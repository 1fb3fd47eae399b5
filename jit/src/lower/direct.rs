//! Lowering of the builtins with typed shims (`crate::direct`): noise and
//! its derivatives, splines, colour, geometry, matrices, strings.
//!
//! String arguments naming a kind (noise kind, spline basis, colour space)
//! are resolved at compile time when they are constants (an unknown
//! constant is a compile error with the interpreter's message), and
//! otherwise once per call from the string id through the shader's
//! string table (`nimbus_noise_kind` & co., no allocation).
//!
//! Builtins returning new strings (`concat`, `substr`, `format`) would need
//! to allocate string ids at run time; compiled shaders reject them with
//! [`JitError::Unsupported`] naming the builtin (the interpreter runs them).
//! `stoi`/`stof` are folded when their argument is a constant and rejected
//! otherwise; `hash(string)` is rejected as the interpreter rejects it.
//!
//! Imports `function` of `lower/`.

use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{InstBuilder, Value, types};
use nimbus_lang::ir::{Expression, Handle, Literal};
use nimbus_lang::library::color::ColorSpace;
use nimbus_lang::library::math;
use nimbus_lang::library::noise::NoiseKind;
use nimbus_lang::library::spline::Basis;
use nimbus_lang::types::{BaseType, Type};

use super::function::{Lower, Lowered, PTR, Repr, mem, repr};
use crate::direct::{basis_code, noise_code, space_code};
use crate::error::JitError;
use crate::strings::StringTable;

fn unsupported(m: impl Into<String>) -> JitError {
    JitError::Unsupported(m.into())
}

impl Lower<'_, '_, '_> {
    /// The address of the shader's string table, as a constant.
    fn table_ptr(&mut self) -> Value {
        let p = &*self.shared.strings as *const StringTable as i64;
        self.builder.ins().iconst(PTR, p)
    }

    pub(super) fn const_string(&self, h: Handle<Expression>) -> Result<Option<&str>, JitError> {
        Ok(match self.expr(h)? {
            Expression::Literal(Literal::String(s)) => Some(s.as_str()),
            _ => None,
        })
    }

    /// The `i32` code of a string argument naming an enumeration: a
    /// constant when the string is one (`of_name` says what it means or why
    /// it is bad), else the run-time resolution by shim `resolve`.
    fn name_code(
        &mut self,
        h: Handle<Expression>,
        of_name: impl Fn(&str) -> Result<i32, String>,
        resolve: &'static str,
    ) -> Result<Value, JitError> {
        if let Some(s) = self.const_string(h)? {
            let code = of_name(s).map_err(JitError::Unsupported)?;
            return Ok(self.builder.ins().iconst(types::I32, code as i64));
        }
        let id = self.value(h)?.scalar()?;
        let t = self.table_ptr();
        self.call_shim(resolve, &[t, id])?
            .ok_or_else(|| JitError::Codegen(format!("{resolve} returns nothing")))
    }

    /// Calls a shim writing a triple to its first (pointer) argument.
    fn triple_call(&mut self, sym: &'static str, rest: &[Value]) -> Result<Lowered, JitError> {
        let (s, a) = self.slot(12);
        let mut args = vec![a];
        args.extend_from_slice(rest);
        self.call_shim(sym, &args)?;
        Ok(Lowered::Triple([0, 4, 8].map(|o| self.builder.ins().stack_load(PTR, types::F32, s, o))))
    }

    fn scalar_call(&mut self, sym: &'static str, args: &[Value]) -> Result<Value, JitError> {
        self.call_shim(sym, args)?.ok_or_else(|| JitError::Codegen(format!("{sym} returns nothing")))
    }

    fn arg_float(&mut self, h: Handle<Expression>) -> Result<Value, JitError> {
        let v = self.value(h)?;
        let t = self.ty(h)?;
        self.coerce(v, t, Type::FLOAT)?.scalar()
    }

    fn arg_triple(&mut self, h: Handle<Expression>) -> Result<[Value; 3], JitError> {
        let v = self.value(h)?;
        let t = self.ty(h)?;
        match v {
            Lowered::Triple(t) => Ok(t),
            _ => self.coerce(v, t, Type::VECTOR)?.triple(),
        }
    }

    /// Consecutive triples in a fresh stack slot; returns its address.
    fn triples_in_memory(&mut self, ts: &[[Value; 3]]) -> Value {
        let (s, a) = self.slot(12 * ts.len() as u32);
        for (i, t) in ts.iter().enumerate() {
            for (k, x) in t.iter().enumerate() {
                self.builder.ins().stack_store(PTR, *x, s, (12 * i + 4 * k) as i32);
            }
        }
        a
    }

    fn int_result(&mut self, b: Value) -> Lowered {
        Lowered::Scalar(self.bool_to_int(b))
    }

    /// Lowers pure builtin `name(args) -> rty` through a typed shim or
    /// inline code, if it is one of those (see the module docs); `None`
    /// leaves it to the caller.
    pub(super) fn direct_builtin(
        &mut self,
        name: &'static str,
        args: &[Handle<Expression>],
        rty: Type,
    ) -> Result<Option<Lowered>, JitError> {
        let tys: Vec<Type> = args.iter().map(|a| self.ty(*a)).collect::<Result<_, _>>()?;
        let all_int = tys.iter().all(|t| *t == Type::INT);
        let v = match (name, args) {
            ("noise" | "snoise" | "pnoise" | "psnoise" | "cellnoise" | "hashnoise", _) => {
                self.noise(name, args, &tys, rty)?
            }
            ("__dnoise" | "__dsnoise" | "__dpnoise" | "__dpsnoise", _) => {
                self.dnoise(name, args, &tys, rty)?
            }
            ("spline" | "splineinverse", _) => self.spline(name, args, &tys, rty)?,
            ("blackbody", [t]) => {
                let t = self.arg_float(*t)?;
                self.triple_call("nimbus_blackbody", &[t])?
            }
            ("wavelength_color", [l]) => {
                let l = self.arg_float(*l)?;
                self.triple_call("nimbus_wavelength_color", &[l])?
            }
            ("transformc", [..]) if args.len() == 2 || args.len() == 3 => {
                let space = |s: &str| {
                    ColorSpace::from_name(s)
                        .map(space_code)
                        .ok_or_else(|| format!("unknown color space \"{s}\" (Nimbus has no OCIO)"))
                };
                let (from, to, c) = if args.len() == 2 {
                    let from = self.builder.ins().iconst(types::I32, space_code(ColorSpace::Rgb) as i64);
                    (from, self.name_code(args[0], space, "nimbus_color_space")?, args[1])
                } else {
                    let from = self.name_code(args[0], space, "nimbus_color_space")?;
                    (from, self.name_code(args[1], space, "nimbus_color_space")?, args[2])
                };
                let c = self.arg_triple(c)?;
                self.triple_call("nimbus_transformc", &[from, to, c[0], c[1], c[2]])?
            }
            ("isnan" | "isinf" | "isfinite", [x]) => {
                let x = self.arg_float(*x)?;
                let b = match name {
                    "isnan" => self.builder.ins().fcmp(FloatCC::Unordered, x, x),
                    _ => {
                        let a = self.builder.ins().fabs(x);
                        let inf = self.builder.ins().f32const(f32::INFINITY);
                        let cc = if name == "isinf" { FloatCC::Equal } else { FloatCC::LessThan };
                        self.builder.ins().fcmp(cc, a, inf)
                    }
                };
                self.int_result(b)
            }
            ("select", [x, y, c]) => self.select(*x, *y, *c, rty)?,
            ("fmod" | "mod", [a, b]) if all_int && rty == Type::INT => {
                let (a, b) = (self.value(*a)?.scalar()?, self.value(*b)?.scalar()?);
                let sym = if name == "fmod" { "nimbus_fmod_i" } else { "nimbus_mod_i" };
                Lowered::Scalar(self.scalar_call(sym, &[a, b])?)
            }
            ("hash", _) => self.hash(args, &tys)?,
            ("distance", [a, b, q]) => {
                let t = [self.arg_triple(*a)?, self.arg_triple(*b)?, self.arg_triple(*q)?];
                let p = self.triples_in_memory(&t);
                Lowered::Scalar(self.scalar_call("nimbus_distance_segment", &[p])?)
            }
            ("faceforward", [n, i, nref]) => {
                let t = [self.arg_triple(*n)?, self.arg_triple(*i)?, self.arg_triple(*nref)?];
                let p = self.triples_in_memory(&t);
                self.triple_call("nimbus_faceforward", &[p])?
            }
            ("faceforward", [n, i]) => {
                // faceforward(N, I) uses the geometric normal (as the
                // interpreter).
                let o = crate::abi::global_offset(nimbus_lang::ir::Global::Ng).unwrap_or(0) as i32;
                let ng = [0, 4, 8].map(|k| self.builder.ins().load(types::F32, mem(), self.globals, o + k));
                let t = [self.arg_triple(*n)?, self.arg_triple(*i)?, ng];
                let p = self.triples_in_memory(&t);
                self.triple_call("nimbus_faceforward", &[p])?
            }
            ("reflect", [i, n]) => {
                let t = [self.arg_triple(*i)?, self.arg_triple(*n)?];
                let p = self.triples_in_memory(&t);
                self.triple_call("nimbus_reflect", &[p])?
            }
            ("refract", [i, n, eta]) => {
                let t = [self.arg_triple(*i)?, self.arg_triple(*n)?];
                let eta = self.arg_float(*eta)?;
                let p = self.triples_in_memory(&t);
                self.triple_call("nimbus_refract", &[p, eta])?
            }
            ("rotate", [p, angle, axis]) => {
                let z = self.builder.ins().f32const(0.0);
                let t = [self.arg_triple(*p)?, [z; 3], self.arg_triple(*axis)?];
                let angle = self.arg_float(*angle)?;
                let p = self.triples_in_memory(&t);
                self.triple_call("nimbus_rotate", &[p, angle])?
            }
            ("rotate", [p, angle, a, b]) => {
                let t = [self.arg_triple(*p)?, self.arg_triple(*a)?, self.arg_triple(*b)?];
                let angle = self.arg_float(*angle)?;
                let p = self.triples_in_memory(&t);
                self.triple_call("nimbus_rotate", &[p, angle])?
            }
            ("determinant", [m]) if tys[0] == Type::MATRIX => {
                let m = self.value(*m)?.address()?;
                Lowered::Scalar(self.scalar_call("nimbus_determinant", &[m])?)
            }
            ("inverse" | "transpose", [m]) if tys[0] == Type::MATRIX => {
                let m = self.value(*m)?.address()?;
                let (_, out) = self.slot(64);
                let sym = if name == "inverse" { "nimbus_inverse" } else { "nimbus_transpose" };
                self.call_shim(sym, &[out, m])?;
                Lowered::Memory(out)
            }
            ("transform", _) => self.transform(args, &tys, rty)?,
            ("strlen", [s]) => {
                let id = self.value(*s)?.scalar()?;
                let t = self.table_ptr();
                Lowered::Scalar(self.scalar_call("nimbus_strlen", &[t, id])?)
            }
            ("startswith" | "endswith", [a, b]) => {
                let (a, b) = (self.value(*a)?.scalar()?, self.value(*b)?.scalar()?);
                let t = self.table_ptr();
                let sym = if name == "startswith" { "nimbus_startswith" } else { "nimbus_endswith" };
                Lowered::Scalar(self.scalar_call(sym, &[t, a, b])?)
            }
            ("stoi" | "stof", [s]) => {
                let Some(text) = self.const_string(*s)? else {
                    return Err(unsupported(format!(
                        "builtin `{name}` of a string that is not a constant (the interpreter runs it)"
                    )));
                };
                let v = nimbus_lang::interp::call_pure_builtin(
                    name,
                    &[nimbus_lang::interp::Value::String(text.to_owned())],
                    rty,
                )
                .map_err(JitError::Unsupported)?;
                match v {
                    nimbus_lang::interp::Value::Int(i) => {
                        Lowered::Scalar(self.builder.ins().iconst(types::I32, i as i64))
                    }
                    nimbus_lang::interp::Value::Float(x) => Lowered::Scalar(self.builder.ins().f32const(x)),
                    _ => return Err(JitError::InvalidIr(format!("{name} result of type {rty}"))),
                }
            }
            ("concat" | "substr" | "format", _) => {
                return Err(unsupported(format!(
                    "builtin `{name}` creates a string at run time, which compiled shaders cannot do \
                     (the interpreter runs it)"
                )));
            }
            ("arraylength", [a]) if tys[0].array.is_some() => {
                Lowered::Scalar(self.builder.ins().iconst(types::I32, tys[0].array.unwrap_or(0) as i64))
            }
            _ => return Ok(None),
        };
        Ok(Some(v))
    }

    fn select(
        &mut self,
        x: Handle<Expression>,
        y: Handle<Expression>,
        c: Handle<Expression>,
        rty: Type,
    ) -> Result<Lowered, JitError> {
        let cty = self.ty(c)?;
        let cv = self.value(c)?;
        // The interpreter's test: `c != 0` (a NaN condition is true).
        let truth = |this: &mut Self, v: Value, t: Type| -> Value {
            if t == Type::INT {
                this.builder.ins().icmp_imm_s(IntCC::NotEqual, v, 0)
            } else {
                let z = this.builder.ins().f32const(0.0);
                this.builder.ins().fcmp(FloatCC::NotEqual, v, z)
            }
        };
        Ok(match repr(rty)? {
            Repr::Int => {
                let (xv, yv) = (self.value(x)?.scalar()?, self.value(y)?.scalar()?);
                let cs = truth(self, cv.scalar()?, cty);
                Lowered::Scalar(self.builder.ins().select(cs, yv, xv))
            }
            Repr::Float => {
                let (xv, yv) = (self.arg_float(x)?, self.arg_float(y)?);
                let cf = if cty == Type::INT { cv.scalar()? } else { self.arg_float(c)? };
                let cs = truth(self, cf, if cty == Type::INT { Type::INT } else { Type::FLOAT });
                Lowered::Scalar(self.builder.ins().select(cs, yv, xv))
            }
            Repr::Triple => {
                let (xv, yv) = (self.arg_triple(x)?, self.arg_triple(y)?);
                let conds: [Value; 3] = match cv {
                    Lowered::Triple(t) => t.map(|k| truth(self, k, Type::FLOAT)),
                    Lowered::Scalar(s) => {
                        let c = if cty == Type::INT {
                            truth(self, s, Type::INT)
                        } else {
                            truth(self, s, Type::FLOAT)
                        };
                        [c; 3]
                    }
                    Lowered::Memory(_) | Lowered::Closure(_) => {
                        return Err(JitError::InvalidIr("select condition in memory".into()));
                    }
                };
                Lowered::Triple([0, 1, 2].map(|k| self.builder.ins().select(conds[k], yv[k], xv[k])))
            }
            Repr::Memory => return Err(unsupported(format!("select of {rty}"))),
        })
    }

    fn hash(&mut self, args: &[Handle<Expression>], tys: &[Type]) -> Result<Lowered, JitError> {
        let b = |t: Type| match t.base {
            _ if t.array.is_some() => '?',
            BaseType::Int => 'i',
            BaseType::Float => 'f',
            BaseType::String => 's',
            b if b.is_triple() => 'p',
            _ => '?',
        };
        let shape: String = tys.iter().map(|t| b(*t)).collect();
        let mut flat = Vec::new();
        for (a, t) in args.iter().zip(tys) {
            match (repr(*t)?, self.value(*a)?) {
                (Repr::Triple, Lowered::Triple(v)) => flat.extend(v),
                (_, Lowered::Scalar(v)) => flat.push(v),
                _ => return Err(unsupported("builtin `hash` of this argument type")),
            }
        }
        let sym = match shape.as_str() {
            "i" => "nimbus_hash_i",
            "f" => "nimbus_hash1",
            "ff" => "nimbus_hash2",
            "p" => "nimbus_hash3",
            "pf" => "nimbus_hash4",
            "s" => {
                return Err(unsupported(
                    "builtin `hash(string)` needs OSL-exact string hashing, which nimbus_lang::library \
                     does not provide yet",
                ));
            }
            _ => return Err(unsupported(format!("builtin `hash` of ({shape})"))),
        };
        Ok(Lowered::Scalar(self.scalar_call(sym, &flat)?))
    }

    fn noise(
        &mut self,
        name: &'static str,
        args: &[Handle<Expression>],
        tys: &[Type],
        rty: Type,
    ) -> Result<Lowered, JitError> {
        let named = tys.first().is_some_and(|t| t.base == BaseType::String && t.array.is_none());
        let (kind, const_kind, rest, rest_tys) = if named {
            let const_kind = match self.const_string(args[0])? {
                Some(k) => Some(
                    NoiseKind::from_name(k)
                        .ok_or_else(|| unsupported(format!("{name}: unknown noise type \"{k}\"")))?,
                ),
                None => None,
            };
            let kind = self.name_code(
                args[0],
                |k| {
                    NoiseKind::from_name(k)
                        .map(noise_code)
                        .ok_or_else(|| format!("unknown noise type \"{k}\""))
                },
                "nimbus_noise_kind",
            )?;
            (kind, const_kind, &args[1..], &tys[1..])
        } else {
            let k = match name {
                "snoise" | "psnoise" => NoiseKind::Perlin,
                "cellnoise" => NoiseKind::Cell,
                "hashnoise" => NoiseKind::Hash,
                _ => NoiseKind::UPerlin,
            };
            (self.builder.ins().iconst(types::I32, noise_code(k) as i64), Some(k), args, tys)
        };
        let periodic = name.starts_with('p');
        let triple_in = rest_tys.first().is_some_and(|t| t.is_triple());
        // Dimension: float 1 or 2 (x, y), point 3 or 4 (p, t); periodic
        // forms carry as many period arguments.
        let dims = match (triple_in, rest.len(), periodic) {
            (false, 1, false) | (false, 2, true) => 1,
            (false, 2, false) | (false, 4, true) => 2,
            (true, 1, false) | (true, 2, true) => 3,
            (true, 2, false) | (true, 4, true) => 4,
            _ => return Err(unsupported(format!("builtin `{name}` with {} arguments", args.len()))),
        };
        let mut flat = Vec::new();
        for (a, t) in rest.iter().zip(rest_tys) {
            if t.is_triple() {
                flat.extend(self.arg_triple(*a)?);
            } else {
                flat.push(self.arg_float(*a)?);
            }
        }
        let triple_out = rty.is_triple();
        if !triple_out && repr(rty)? != Repr::Float {
            return Err(unsupported(format!("builtin `{name}` returning {rty}")));
        }
        // The hot forms of fBm loops: one direct call, no kind dispatch.
        if !periodic && !triple_out {
            let fixed = match (const_kind, dims) {
                (Some(NoiseKind::Perlin), 3) => Some("nimbus_perlin3"),
                (Some(NoiseKind::UPerlin), 3) => Some("nimbus_uperlin3"),
                (Some(NoiseKind::Perlin), 4) => Some("nimbus_perlin4"),
                (Some(NoiseKind::UPerlin), 4) => Some("nimbus_uperlin4"),
                _ => None,
            };
            if let Some(sym) = fixed {
                return Ok(Lowered::Scalar(self.scalar_call(sym, &flat)?));
            }
        }
        let sym = match (periodic, triple_out, dims) {
            (false, false, 1) => "nimbus_noise1",
            (false, false, 2) => "nimbus_noise2",
            (false, false, 3) => "nimbus_noise3",
            (false, false, _) => "nimbus_noise4",
            (true, false, 1) => "nimbus_pnoise1",
            (true, false, 2) => "nimbus_pnoise2",
            (true, false, 3) => "nimbus_pnoise3",
            (true, false, _) => "nimbus_pnoise4",
            (false, true, 1) => "nimbus_vnoise1",
            (false, true, 2) => "nimbus_vnoise2",
            (false, true, 3) => "nimbus_vnoise3",
            (false, true, _) => "nimbus_vnoise4",
            (true, true, 1) => "nimbus_vpnoise1",
            (true, true, 2) => "nimbus_vpnoise2",
            (true, true, 3) => "nimbus_vpnoise3",
            (true, true, _) => "nimbus_vpnoise4",
        };
        let mut call = vec![kind];
        call.extend(flat);
        if triple_out {
            self.triple_call(sym, &call)
        } else {
            Ok(Lowered::Scalar(self.scalar_call(sym, &call)?))
        }
    }

    /// `__d<noise>(args..., d_args...)`, the directional derivative the
    /// derivative pass emits (`nimbus_lang::deriv`): one shim call,
    /// `nimbus_dnoise`, with the coordinates, their derivatives and the
    /// periods in stack slots.
    fn dnoise(
        &mut self,
        name: &'static str,
        args: &[Handle<Expression>],
        tys: &[Type],
        rty: Type,
    ) -> Result<Lowered, JitError> {
        let base = &name[3..];
        let named = tys.first().is_some_and(|t| t.base == BaseType::String && t.array.is_none());
        let (kind, rest, rest_tys) = if named {
            let kind = self.name_code(
                args[0],
                |k| {
                    NoiseKind::from_name(k)
                        .map(noise_code)
                        .ok_or_else(|| format!("unknown noise type \"{k}\""))
                },
                "nimbus_noise_kind",
            )?;
            (kind, &args[1..], &tys[1..])
        } else {
            let k = if base.contains("snoise") { NoiseKind::Perlin } else { NoiseKind::UPerlin };
            (self.builder.ins().iconst(types::I32, noise_code(k) as i64), args, tys)
        };
        if rest.len() % 2 != 0 {
            return Err(unsupported(format!("builtin `{name}` with {} arguments", args.len())));
        }
        let n = rest.len() / 2;
        let npos = if base.starts_with('p') { n / 2 } else { n };
        let flat =
            |this: &mut Self, hs: &[Handle<Expression>], ts: &[Type]| -> Result<Vec<Value>, JitError> {
                let mut out = Vec::new();
                for (a, t) in hs.iter().zip(ts) {
                    if t.is_triple() {
                        out.extend(this.arg_triple(*a)?);
                    } else {
                        out.push(this.arg_float(*a)?);
                    }
                }
                Ok(out)
            };
        let x = flat(self, &rest[..npos], &rest_tys[..npos])?;
        let dx = flat(self, &rest[n..n + npos], &rest_tys[n..n + npos])?;
        let periods = flat(self, &rest[npos..n], &rest_tys[npos..n])?;
        if x.is_empty() || x.len() > 4 || dx.len() != x.len() {
            return Err(unsupported(format!("builtin `{name}` with {} arguments", args.len())));
        }
        let in_memory = |this: &mut Self, vs: &[Value]| {
            let (s, a) = this.slot(16);
            for (i, v) in vs.iter().enumerate() {
                this.builder.ins().stack_store(PTR, *v, s, 4 * i as i32);
            }
            a
        };
        let xp = in_memory(self, &x);
        let dxp = in_memory(self, &dx);
        let pp =
            if periods.is_empty() { self.builder.ins().iconst(PTR, 0) } else { in_memory(self, &periods) };
        let dims = self.builder.ins().iconst(types::I32, x.len() as i64);
        let r = self.triple_call("nimbus_dnoise", &[kind, dims, xp, dxp, pp])?;
        if rty.is_triple() {
            Ok(r)
        } else {
            let Lowered::Triple([c0, _, _]) = r else { unreachable!("triple_call gives a triple") };
            Ok(Lowered::Scalar(c0))
        }
    }

    fn spline(
        &mut self,
        name: &'static str,
        args: &[Handle<Expression>],
        tys: &[Type],
        rty: Type,
    ) -> Result<Lowered, JitError> {
        if args.len() < 3 || tys[0] != Type::STRING {
            return Err(unsupported(format!("builtin `{name}` with {} arguments", args.len())));
        }
        let basis =
            self.name_code(args[0], |b| Ok(basis_code(Basis::from_name(b))), "nimbus_spline_basis")?;
        let x = self.arg_float(args[1])?;
        let triple = rty.is_triple();
        let elem = if triple { 12 } else { 4 };
        let rest = &args[2..];
        let rest_tys = &tys[2..];
        let (ptr, n) = match (rest, rest_tys) {
            ([k], [t]) if t.array.is_some() => {
                let p = self.value(*k)?.address()?;
                (p, self.builder.ins().iconst(types::I32, t.array.unwrap_or(0) as i64))
            }
            ([c, k], [ct, t]) if *ct == Type::INT && t.array.is_some() => {
                let p = self.value(*k)?.address()?;
                let c = self.value(*c)?.scalar()?;
                // The first `count` knots, the count clamped to the array.
                let len = self.builder.ins().iconst(types::I32, t.array.unwrap_or(0) as i64);
                let zero = self.builder.ins().iconst(types::I32, 0);
                let c = self.builder.ins().smax(c, zero);
                (p, self.builder.ins().smin(c, len))
            }
            _ => {
                let (s, a) = self.slot(elem * rest.len() as u32);
                for (i, k) in rest.iter().enumerate() {
                    if triple {
                        let t = self.arg_triple(*k)?;
                        for (c, x) in t.iter().enumerate() {
                            self.builder.ins().stack_store(PTR, *x, s, (12 * i + 4 * c) as i32);
                        }
                    } else {
                        let v = self.arg_float(*k)?;
                        self.builder.ins().stack_store(PTR, v, s, (4 * i) as i32);
                    }
                }
                (a, self.builder.ins().iconst(types::I32, rest.len() as i64))
            }
        };
        Ok(match (name, triple) {
            ("spline", false) => Lowered::Scalar(self.scalar_call("nimbus_spline", &[basis, x, ptr, n])?),
            ("spline", true) => self.triple_call("nimbus_spline3", &[basis, x, ptr, n])?,
            ("splineinverse", false) => {
                Lowered::Scalar(self.scalar_call("nimbus_splineinverse", &[basis, x, ptr, n])?)
            }
            _ => return Err(unsupported(format!("builtin `{name}` returning {rty}"))),
        })
    }

    fn transform(
        &mut self,
        args: &[Handle<Expression>],
        tys: &[Type],
        rty: Type,
    ) -> Result<Lowered, JitError> {
        let space = |this: &Self, h: Handle<Expression>| -> Result<[f32; 16], JitError> {
            let s = this.const_string(h)?.ok_or_else(|| {
                unsupported("transform with a space name that is not a constant (the interpreter runs it)")
            })?;
            nimbus_lang::interp::transform_space_matrix(s)
                .ok_or_else(|| unsupported(format!("transform: unknown space \"{s}\"")))
        };
        // The matrices exactly as the interpreter builds them.
        let (m, p) = match (args, tys) {
            ([m, p], [mt, _]) if *mt == Type::MATRIX => {
                let m = self.value(*m)?.address()?;
                let what = match rty.base {
                    BaseType::Point => 0,
                    BaseType::Normal => 2,
                    _ => 1,
                };
                let what = self.builder.ins().iconst(types::I32, what);
                let v = self.arg_triple(*p)?;
                return self.triple_call("nimbus_transform", &[m, what, v[0], v[1], v[2]]);
            }
            ([to, p], _) => (math::inverse(&space(self, *to)?), *p),
            ([from, to, p], _) => {
                let (a, b) = (space(self, *from)?, space(self, *to)?);
                (math::mat_mul(&a, &math::inverse(&b)), *p)
            }
            _ => return Err(unsupported(format!("transform with {} arguments", args.len()))),
        };
        // A named space gives a compile-time matrix: the product is inline,
        // with `math::transform_*`'s operations in their order (the normal
        // form's inverse transpose is computed here, as the interpreter
        // computes it at run time, from the same matrix).
        let v = self.arg_triple(p)?;
        Ok(Lowered::Triple(match rty.base {
            BaseType::Point => self.transform_point_const(&m, v),
            BaseType::Normal => self.transform_vector_const(&math::transpose(&math::inverse(&m)), v),
            _ => self.transform_vector_const(&m, v),
        }))
    }

    /// `x*m[0][c] + y*m[1][c] + z*m[2][c]` (+ `m[3][c]` when `affine`),
    /// summed left to right as `math::transform_point`/`_vector` do.
    fn transform_row(&mut self, m: &[f32; 16], v: [Value; 3], c: usize, affine: bool) -> Value {
        let mut acc = None;
        for (r, x) in v.into_iter().enumerate() {
            let k = self.builder.ins().f32const(m[4 * r + c]);
            let p = self.builder.ins().fmul(x, k);
            acc = Some(match acc {
                Some(a) => self.builder.ins().fadd(a, p),
                None => p,
            });
        }
        let acc = acc.unwrap_or_else(|| self.builder.ins().f32const(0.0));
        if affine {
            let k = self.builder.ins().f32const(m[12 + c]);
            self.builder.ins().fadd(acc, k)
        } else {
            acc
        }
    }

    /// `math::transform_point` with a constant matrix: the homogeneous
    /// divide, and 0 when `w == 0`.
    fn transform_point_const(&mut self, m: &[f32; 16], v: [Value; 3]) -> [Value; 3] {
        let abc = [0, 1, 2].map(|c| self.transform_row(m, v, c, true));
        let w = self.transform_row(m, v, 3, true);
        if [m[3], m[7], m[11], m[15]] == [0.0, 0.0, 0.0, 1.0] {
            // Affine (every named space, "object" = "world" included):
            // `w = x*0 + y*0 + z*0 + 1` is exactly 1 when x, y, z are
            // finite (each product a signed zero) and NaN otherwise, never
            // 0. So `a / w` is `a * w`: `a` itself when w is 1 (exact,
            // `-0` kept), NaN when w is NaN, as the division gives; a
            // multiply instead of three divisions.
            return abc.map(|a| self.builder.ins().fmul(a, w));
        }
        let zero = self.builder.ins().f32const(0.0);
        // `w != 0.0` is true for a NaN `w`, as in Rust.
        let ok = self.builder.ins().fcmp(FloatCC::NotEqual, w, zero);
        abc.map(|a| {
            let q = self.builder.ins().fdiv(a, w);
            self.builder.ins().select(ok, q, zero)
        })
    }

    fn transform_vector_const(&mut self, m: &[f32; 16], v: [Value; 3]) -> [Value; 3] {
        [0, 1, 2].map(|c| self.transform_row(m, v, c, false))
    }
}
