//! Linking a [`ShaderGroup`] into ONE shader function.
//!
//! Each layer's shader is checked on its own (by the caller's resolver),
//! then copied into the *group function* at IR level, layer after layer in
//! group order (upstream layers come first, see [`super`]):
//!
//! - Expressions, locals and statements of a layer are copied with their
//!   handles shifted; a layer's expressions stay contiguous and in order,
//!   so the copied `Emit` ranges and the "operands come first" rule hold.
//! - Every parameter of a layer becomes a local of the group function
//!   (named `layer.param`), initialised, in declaration order, by the first
//!   of: its connection (the upstream output's final value), a field bound
//!   by name, its instance value (a literal store, so an optimizer can
//!   fold it), its default code. The root layer's outputs are not locals
//!   but the group function's own output arguments.
//! - `isconnected(p)` folds to a literal: 1 if `p` is connected from
//!   upstream, 2 if `p` is an output connected to a downstream layer, 3 for
//!   both, else 0 (OSL's values). A field bound by name is not a
//!   connection (as OSL's userdata), so `isconnected` is 0 for it.
//! - A `return` (or `exit()`) ends only its layer: a layer whose code
//!   returns is wrapped in a one-trip `Loop`; a `Return` becomes `Break`,
//!   and a return inside a nested loop also sets a per-layer flag that is
//!   tested after each enclosing loop to break out to the layer's end. (The
//!   one trip costs one unit of the loop budget.) A return in a loop's
//!   step (`continuing`) cannot be expressed this way and is reported.
//! - User functions of every distinct shader module are appended to the
//!   module's function arena once (their calls remapped), and struct
//!   definitions are merged (equal definitions are shared). Function names
//!   may repeat; functions are told apart by handle.
//!
//! # Fields bound by name
//!
//! [`LinkOptions::fields`] lists the fields a volume offers. An
//! unconnected input parameter of any layer whose name is a field's name,
//! with a compatible type (a 1-component field: `float`; 3 components:
//! `color point vector normal`), reads that field, if the layer reads the
//! parameter at all (after `isconnected` folding and the constant branches
//! it decides). The group function's input arguments are exactly those
//! fields, one per field name (shared by every layer that reads it), in the
//! order of [`LinkOptions::fields`]; [`LinkedGroup::field_params`] names
//! them. A triple field's argument has the type of its first reader (later
//! readers of another triple type see a relabelling `Convert`). The runtime
//! fills these arguments per sample through the usual shader-parameter
//! interfaces (the interpreter's `ShaderInputs`, the JIT's parameter
//! block); an argument left unset is zero.
//!
//! After the field arguments come the root layer's output parameters, in
//! declaration order ([`LinkedGroup::outputs`]).
//!
//! The steps of [`link`], in order: `resolve_layers` (each layer's
//! checked shader), `plan_sources` (values and connections checked; where
//! each parameter's value comes from, with the plan's types in
//! [`super::plan`]), `bind_fields` (with [`super::reads`]), `build_module`
//! (with [`super::copy`]), then validation and the optional optimizer.
//!
//! The linked module passes [`nimbus_lang_front::validate::validate`]; link checks it
//! and reports an internal error instead of returning invalid IR.

use std::collections::{HashMap, HashSet};

use super::copy::{LayerCopy, copy_user_function, merge_structs, remap_type};
use super::model::{InstanceValue, Layer, ParamValue, ShaderGroup};
use super::parse::check_structure;
use super::plan::{LayerInfo, Source, Storage, plain_argument, shader_fn};
use super::reads::{isconnected_values, read_params};
use nimbus_lang_front::diagnostics::{Diagnostic, edit_distance};
use nimbus_lang_front::ir::{
    Argument, Function, FunctionKind, Handle, Literal, LocalVariable, Module, Statement,
};
use nimbus_lang_front::span::Span;
use nimbus_lang_front::types::{BaseType, StructId, Type};

/// A field a volume offers, for binding by name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldInput {
    pub name: String,
    /// 1 (scalar) or 3 (vector/color); other counts bind nothing.
    pub components: u32,
}

impl FieldInput {
    pub fn scalar(name: impl Into<String>) -> FieldInput {
        FieldInput { name: name.into(), components: 1 }
    }
    pub fn vector(name: impl Into<String>) -> FieldInput {
        FieldInput { name: name.into(), components: 3 }
    }
}

/// How to link.
#[derive(Clone, Debug, Default)]
pub struct LinkOptions {
    /// Fields that parameters may bind to by name.
    pub fields: Vec<FieldInput>,
    /// Run the IR optimizer ([`crate::opt::optimize`]) on the linked
    /// module: instance values fold into the code, unread parameters,
    /// unconnected outputs of inner layers and dead code go away.
    pub optimize: bool,
}

/// What the linker asks the resolver for: a shader, and for unsized array
/// parameters (`float ramp[]`) that an instance value or connection gives
/// another length, that length (the shader must be checked with it, since
/// `arraylength` is folded at check time).
#[derive(Clone, Debug)]
pub struct ShaderRequest<'a> {
    /// A library name or a path, as the layer wrote it.
    pub shader: &'a str,
    /// `(parameter, length)` for unsized array parameters.
    pub array_lengths: &'a [(String, u32)],
    /// The layer's `shader` statement, to locate resolver errors.
    pub span: Span,
}

/// An output argument of the group function.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupOutput {
    /// The argument's name (the root parameter's name).
    pub name: String,
    pub layer: String,
    pub param: String,
    pub ty: Type,
}

/// A linked group.
#[derive(Clone, Debug)]
pub struct LinkedGroup {
    /// One shader function (`module.shader`) plus the layers' user functions.
    pub module: Module,
    /// The group function's input arguments `0..field_params.len()`: the
    /// bound fields, by name.
    pub field_params: Vec<String>,
    /// The output arguments that follow the field arguments.
    pub outputs: Vec<GroupOutput>,
    /// Warnings (e.g. an instance value overridden by a connection).
    pub warnings: Vec<Diagnostic>,
    /// What the optimizer did, when [`LinkOptions::optimize`] was set.
    pub opt_stats: Option<crate::opt::OptStats>,
}

/// The resolver the linker calls for each distinct (shader, lengths).
pub type Resolver<'r> = dyn FnMut(&ShaderRequest) -> Result<Module, Vec<Diagnostic>> + 'r;

/// A distinct resolver request: the shader and its unsized-array lengths.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
struct RequestKey {
    shader: String,
    array_lengths: Vec<(String, u32)>,
}

/// Links `group` (see the module docs). `resolve` is called once per
/// distinct shader request. Errors and warnings are all returned together
/// on failure.
pub fn link(
    group: &ShaderGroup,
    opts: &LinkOptions,
    resolve: &mut Resolver<'_>,
) -> Result<LinkedGroup, Vec<Diagnostic>> {
    let mut diags = check_structure(group);
    if diags.iter().any(Diagnostic::is_error) {
        return Err(diags);
    }
    let (modules, layer_module) = resolve_layers(group, resolve, &mut diags);
    if diags.iter().any(Diagnostic::is_error) {
        return Err(diags);
    }
    let mut infos = plan_sources(group, &modules, &layer_module, &mut diags);
    if diags.iter().any(Diagnostic::is_error) {
        return Err(diags);
    }
    let (field_readers, field_params) = bind_fields(opts, &modules, &mut infos);
    let (mut out, outputs) =
        build_module(group, opts, &modules, &infos, &field_readers, &field_params, &mut diags);
    if diags.iter().any(Diagnostic::is_error) {
        return Err(diags);
    }
    if let Err(errs) = nimbus_lang_front::validate::validate(&out) {
        let msgs: Vec<String> = errs.iter().take(5).map(|e| e.to_string()).collect();
        diags.push(
            Diagnostic::error(
                format!("internal error: linking group `{}` produced invalid IR", group.name),
                group.span,
            )
            .with_note(msgs.join("; ")),
        );
        return Err(diags);
    }
    // The optimizer keeps the arguments (the ABI) and the meaning, bit for
    // bit (see `opt`), and its output validates whenever its input does.
    let opt_stats = opts.optimize.then(|| crate::opt::optimize(&mut out));
    Ok(LinkedGroup {
        opt_stats,
        module: out,
        field_params: field_params.iter().map(|&fi| opts.fields[fi].name.clone()).collect(),
        outputs,
        warnings: diags,
    })
}

/// Step 1: resolves every layer's shader (again with other lengths for
/// unsized arrays given another length by an instance value or a
/// connection). Returns the distinct modules and each layer's index into
/// them.
fn resolve_layers(
    group: &ShaderGroup,
    resolve: &mut Resolver<'_>,
    diags: &mut Vec<Diagnostic>,
) -> (Vec<Module>, Vec<usize>) {
    let mut modules: Vec<Module> = Vec::new();
    let mut cache: HashMap<RequestKey, usize> = HashMap::new();
    let mut layer_module: Vec<Option<usize>> = Vec::new();
    for (k, layer) in group.layers.iter().enumerate() {
        let Some(first) = get_module(resolve, &mut modules, &mut cache, layer, Vec::new(), diags) else {
            layer_module.push(None);
            continue;
        };
        // Unsized arrays given another length by an instance value or a
        // connection: check the shader again with that length.
        let f = shader_fn(&modules[first]);
        let mut lengths = Vec::new();
        for a in f.arguments.iter().filter(|a| a.unsized_array) {
            let want = if let Some(c) =
                group.connections.iter().find(|c| c.dst_layer == layer.name && c.dst_param == a.name)
            {
                // The source layer is upstream, so already resolved.
                let src = group.layer_index(&c.src_layer).and_then(|j| layer_module[j]);
                src.and_then(|m| {
                    let sf = shader_fn(&modules[m]);
                    sf.arguments.iter().find(|p| p.name == c.src_param).and_then(|p| p.ty.array)
                })
            } else if let Some(v) = layer.values.iter().find(|v| v.param == a.name) {
                let per = scalars_per_element(a.ty.base);
                (per > 0 && v.value.len() % per == 0 && !v.value.is_empty())
                    .then(|| (v.value.len() / per) as u32)
            } else {
                None
            };
            if let Some(n) = want
                && Some(n) != a.ty.array
            {
                lengths.push((a.name.clone(), n));
            }
        }
        let chosen = if lengths.is_empty() {
            Some(first)
        } else {
            let want = lengths.clone();
            let got = get_module(resolve, &mut modules, &mut cache, layer, lengths, diags);
            if let Some(m) = got {
                let f = shader_fn(&modules[m]);
                for (p, n) in &want {
                    let ok = f.arguments.iter().any(|a| &a.name == p && a.ty.array == Some(*n));
                    if !ok {
                        diags.push(Diagnostic::error(
                            format!(
                                "layer `{}`: the resolver did not give `{p}` the length {n}",
                                group.layers[k].name
                            ),
                            group.layers[k].span,
                        ));
                    }
                }
            }
            got
        };
        layer_module.push(chosen);
    }
    // A layer without a module has an error reported: link stops before
    // reading its index.
    let layer_module = layer_module.into_iter().map(|m| m.unwrap_or(0)).collect();
    (modules, layer_module)
}

/// Step 2: checks instance values and connections against the layers'
/// shaders and records where each parameter's value comes from and its
/// `isconnected` value.
fn plan_sources(
    group: &ShaderGroup,
    modules: &[Module],
    layer_module: &[usize],
    diags: &mut Vec<Diagnostic>,
) -> Vec<LayerInfo> {
    let mut infos = Vec::new();
    for (k, layer) in group.layers.iter().enumerate() {
        let f = shader_fn(&modules[layer_module[k]]);
        let mut sources = vec![Source::Default; f.arguments.len()];
        let mut connected = vec![0i32; f.arguments.len()];
        for v in &layer.values {
            let Some(i) = f.arguments.iter().position(|a| a.name == v.param) else {
                diags.push(unknown_param(f, &layer.name, &v.param, v.span));
                continue;
            };
            match instance_literal(&modules[layer_module[k]], &f.arguments[i], v) {
                Ok(lit) => sources[i] = Source::Instance(lit),
                Err(d) => diags.push(d),
            }
        }
        for c in group.connections.iter().filter(|c| c.dst_layer == layer.name) {
            let Some(j) = group.layer_index(&c.src_layer) else { continue };
            let sf = shader_fn(&modules[layer_module[j]]);
            let Some(q) = sf.arguments.iter().position(|a| a.name == c.src_param) else {
                diags.push(unknown_param(sf, &c.src_layer, &c.src_param, c.span));
                continue;
            };
            let Some(i) = f.arguments.iter().position(|a| a.name == c.dst_param) else {
                diags.push(unknown_param(f, &c.dst_layer, &c.dst_param, c.span));
                continue;
            };
            let (sa, da) = (&sf.arguments[q], &f.arguments[i]);
            if !sa.is_output {
                diags.push(
                    Diagnostic::error(
                        format!("`{}.{}` is not an output parameter", c.src_layer, c.src_param),
                        c.span,
                    )
                    .with_label_text("connected from here")
                    .with_secondary(sa.span, "declared here without `output`")
                    .with_help("only `output` parameters can feed a connection"),
                );
                continue;
            }
            if da.is_output {
                diags.push(
                    Diagnostic::error(
                        format!("`{}.{}` is an output parameter", c.dst_layer, c.dst_param),
                        c.span,
                    )
                    .with_label_text("connected into here")
                    .with_secondary(da.span, "declared `output` here")
                    .with_help("connect into an input parameter of the downstream layer"),
                );
                continue;
            }
            if !connectable(sa.ty, da.ty) {
                let (st, dt) =
                    (modules[layer_module[j]].type_name(sa.ty), modules[layer_module[k]].type_name(da.ty));
                diags.push(
                    Diagnostic::error(
                        format!(
                            "cannot connect `{st} {}.{}` to `{dt} {}.{}`",
                            c.src_layer, c.src_param, c.dst_layer, c.dst_param
                        ),
                        c.span,
                    )
                    .with_label_text("type-incompatible connection")
                    .with_help(
                        "connected parameters must have the same type; color, point, vector and normal \
                         connect to each other",
                    ),
                );
                continue;
            }
            if let Some(v) = layer.values.iter().find(|v| v.param == c.dst_param) {
                diags.push(
                    Diagnostic::warning(
                        format!("the instance value of `{}.{}` is ignored", c.dst_layer, c.dst_param),
                        v.span,
                    )
                    .with_label_text("this value")
                    .with_secondary(c.span, "the connection wins")
                    .with_note(
                        "value precedence: connection > field bound by name > instance value > default",
                    ),
                );
            }
            sources[i] = Source::Connection(j, q);
            connected[i] |= 1;
        }
        infos.push(LayerInfo { module: layer_module[k], sources, connected });
    }
    for c in &group.connections {
        let Some(j) = group.layer_index(&c.src_layer) else { continue };
        let sf = shader_fn(&modules[layer_module[j]]);
        if let Some(q) = sf.arguments.iter().position(|a| a.name == c.src_param && a.is_output) {
            infos[j].connected[q] |= 2;
        }
    }
    infos
}

/// Step 3: binds fields by name: which parameters read which field (see
/// the module docs). Returns, per field of `opts.fields`, its readers
/// (layer, parameter), and the fields read by anyone, in order.
fn bind_fields(
    opts: &LinkOptions,
    modules: &[Module],
    infos: &mut [LayerInfo],
) -> (Vec<Vec<(usize, usize)>>, Vec<usize>) {
    let mut field_readers: Vec<Vec<(usize, usize)>> = vec![Vec::new(); opts.fields.len()];
    for (k, info) in infos.iter_mut().enumerate() {
        let f = shader_fn(&modules[info.module]);
        let consts = isconnected_values(f, &info.connected);
        let candidates: Vec<(usize, usize)> = f
            .arguments
            .iter()
            .enumerate()
            .filter(|(i, a)| !a.is_output && !matches!(info.sources[*i], Source::Connection(..)))
            .filter_map(|(i, a)| {
                opts.fields.iter().position(|fi| fi.name == a.name && field_fits(fi, a.ty)).map(|fi| (i, fi))
            })
            .collect();
        // Fixpoint: a candidate is bound iff it is read; the defaults of
        // parameters that are not bound (and not otherwise given) run, and
        // may read more parameters.
        let mut bound: HashSet<usize> = candidates.iter().map(|c| c.0).collect();
        loop {
            let mut blocks = vec![&f.body];
            for (i, a) in f.arguments.iter().enumerate() {
                let runs_default = match &info.sources[i] {
                    Source::Default => !bound.contains(&i),
                    _ => false,
                };
                if runs_default && let Some(d) = &a.default {
                    blocks.push(d);
                }
            }
            let reads = read_params(f, &consts, &blocks);
            let now: HashSet<usize> = candidates.iter().map(|c| c.0).filter(|i| reads.contains(i)).collect();
            if now == bound {
                break;
            }
            bound = now;
        }
        for (i, fi) in candidates {
            if bound.contains(&i) {
                info.sources[i] = Source::Field(fi);
                field_readers[fi].push((k, i));
            }
        }
    }
    let field_params: Vec<usize> =
        (0..opts.fields.len()).filter(|&fi| !field_readers[fi].is_empty()).collect();
    (field_readers, field_params)
}

/// Step 4: builds the group module: merged structs, user functions, the
/// group function's arguments (fields, then the root's outputs) and one
/// block per layer. Returns it and the group's outputs.
fn build_module(
    group: &ShaderGroup,
    opts: &LinkOptions,
    modules: &[Module],
    infos: &[LayerInfo],
    field_readers: &[Vec<(usize, usize)>],
    field_params: &[usize],
    diags: &mut Vec<Diagnostic>,
) -> (Module, Vec<GroupOutput>) {
    let mut out = Module::default();
    let mut struct_maps: Vec<Vec<StructId>> = Vec::new();
    let mut fn_maps: Vec<Vec<Option<Handle<Function>>>> = Vec::new();
    let used_modules: HashSet<usize> = infos.iter().map(|i| i.module).collect();
    for (mi, m) in modules.iter().enumerate() {
        let smap = merge_structs(&mut out, m);
        let mut fmap = vec![None; m.functions.len()];
        if used_modules.contains(&mi) {
            let mut next = out.functions.len();
            for (h, _) in m.functions.iter() {
                if Some(h) != m.shader {
                    fmap[h.index()] = Some(Handle::from_index(next));
                    next += 1;
                }
            }
            for (h, f) in m.functions.iter() {
                if Some(h) != m.shader {
                    let copy = copy_user_function(f, &smap, &fmap);
                    out.functions.append(copy, m.functions.get_span(h));
                }
            }
        }
        struct_maps.push(smap);
        fn_maps.push(fmap);
    }
    let root = group.layers.len() - 1;
    let root_fn = shader_fn(&modules[infos[root].module]);
    let kind = match root_fn.kind {
        FunctionKind::Shader(k) => k,
        FunctionKind::User => nimbus_lang_front::ast::ShaderKind::Volume,
    };
    let mut g = Function::new(group.name.clone(), FunctionKind::Shader(kind), Type::VOID, group.span);
    for &fi in field_params {
        let (k, i) = field_readers[fi][0];
        let reader_ty = shader_fn(&modules[infos[k].module]).arguments[i].ty;
        let ty = if opts.fields[fi].components == 1 { Type::FLOAT } else { reader_ty };
        g.arguments.push(plain_argument(&opts.fields[fi].name, ty, false));
    }
    let mut outputs = Vec::new();
    for a in root_fn.arguments.iter().filter(|a| a.is_output) {
        let ty = remap_type(a.ty, &struct_maps[infos[root].module]);
        let mut arg = plain_argument(&a.name, ty, true);
        arg.span = a.span;
        arg.metadata = a.metadata.clone();
        g.arguments.push(arg);
        outputs.push(GroupOutput {
            name: a.name.clone(),
            layer: group.layers[root].name.clone(),
            param: a.name.clone(),
            ty,
        });
    }
    // storage[k][i]: the pointer target of layer k's parameter i.
    let mut storage: Vec<Vec<Storage>> = Vec::new();
    for (k, info) in infos.iter().enumerate() {
        let m = &modules[info.module];
        let f = shader_fn(m);
        let smap = &struct_maps[info.module];
        let mut st = Vec::new();
        let mut out_index = field_params.len() as u32;
        for a in &f.arguments {
            let ty = remap_type(a.ty, smap);
            if k == root && a.is_output {
                st.push(Storage::Arg(out_index, ty));
                out_index += 1;
            } else {
                let name = format!("{}.{}", group.layers[k].name, a.name);
                let l = g.locals.append(LocalVariable { name, ty, span: a.span }, a.span);
                st.push(Storage::Local(l, ty));
            }
        }
        storage.push(st);
        let field_arg: Vec<Option<(u32, Type)>> = (0..opts.fields.len())
            .map(|fi| field_params.iter().position(|&p| p == fi).map(|p| (p as u32, g.arguments[p].ty)))
            .collect();
        let mut cx = LayerCopy {
            g: &mut g,
            m,
            f,
            smap,
            fmap: &fn_maps[info.module],
            consts: isconnected_values(f, &info.connected),
            base: 0,
            local_base: 0,
            arg_ptr: Vec::new(),
            flag: None,
            layer_name: &group.layers[k].name,
            errors: Vec::new(),
        };
        let block = cx.copy_layer(info, k, &storage, &field_arg, group.layers[k].span);
        diags.extend(cx.errors);
        g.body.push(Statement::Block(block), group.layers[k].span);
    }
    let gh = out.functions.append(g, group.span);
    out.shader = Some(gh);
    (out, outputs)
}

/// Resolves (once per distinct request) the module of `layer` checked with
/// the given unsized-array lengths; its index in `modules`.
fn get_module(
    resolve: &mut Resolver<'_>,
    modules: &mut Vec<Module>,
    cache: &mut HashMap<RequestKey, usize>,
    layer: &Layer,
    lengths: Vec<(String, u32)>,
    diags: &mut Vec<Diagnostic>,
) -> Option<usize> {
    let key = RequestKey { shader: layer.shader.clone(), array_lengths: lengths };
    if let Some(&i) = cache.get(&key) {
        return Some(i);
    }
    let req = ShaderRequest { shader: &layer.shader, array_lengths: &key.array_lengths, span: layer.span };
    match resolve(&req) {
        Ok(m) if m.shader.is_some_and(|h| h.index() < m.functions.len()) => {
            modules.push(m);
            cache.insert(key, modules.len() - 1);
            Some(modules.len() - 1)
        }
        Ok(_) => {
            diags.push(
                Diagnostic::error(format!("`{}` declares no shader", layer.shader), layer.span)
                    .with_label_text(format!("layer `{}`", layer.name)),
            );
            None
        }
        Err(ds) => {
            // Say which layer needed the shader, unless the resolver
            // already pointed at the layer.
            let failed = ds.iter().any(Diagnostic::is_error);
            let located = ds.iter().any(|d| d.primary_span() == layer.span);
            diags.extend(ds);
            if failed && !located {
                diags.push(
                    Diagnostic::error(
                        format!("layer `{}`: shader `{}` has errors", layer.name, layer.shader),
                        layer.span,
                    )
                    .with_label_text("used here"),
                );
            }
            None
        }
    }
}

fn field_fits(f: &FieldInput, ty: Type) -> bool {
    match f.components {
        1 => ty == Type::FLOAT,
        3 => ty.is_triple(),
        _ => false,
    }
}

/// OSL's rule: the same type, except that the triples connect to each
/// other (whole values, not arrays of different triples).
fn connectable(src: Type, dst: Type) -> bool {
    src == dst || (src.is_triple() && dst.is_triple())
}

fn scalars_per_element(base: BaseType) -> usize {
    match base {
        BaseType::Int | BaseType::Float | BaseType::String => 1,
        b if b.is_triple() => 3,
        BaseType::Matrix => 16,
        _ => 0,
    }
}

fn unknown_param(f: &Function, layer: &str, param: &str, span: Span) -> Diagnostic {
    let mut d =
        Diagnostic::error(format!("layer `{layer}` (shader `{}`) has no parameter `{param}`", f.name), span)
            .with_label_text("unknown parameter");
    let best = f
        .arguments
        .iter()
        .map(|a| (edit_distance(param, &a.name), &a.name))
        .filter(|(dist, _)| *dist <= 2)
        .min_by_key(|(dist, _)| *dist);
    if let Some((_, name)) = best {
        d = d.with_help(format!("did you mean `{name}`?"));
    } else if !f.arguments.is_empty() {
        let names: Vec<String> = f.arguments.iter().map(|a| format!("`{}`", a.name)).collect();
        d = d.with_help(format!("its parameters are {}", names.join(", ")));
    }
    d
}

/// The literal for an instance value of parameter `a` (whose type already
/// has the value's length for unsized arrays).
fn instance_literal(m: &Module, a: &Argument, v: &InstanceValue) -> Result<Literal, Diagnostic> {
    let ty = a.ty;
    let pname = m.type_name(ty);
    let mismatch = |what: String| {
        Diagnostic::error(format!("wrong instance value for `{pname} {}`: {what}", a.name), v.span)
            .with_label_text("this value")
            .with_secondary(a.span, "the parameter is declared here")
    };
    if let Some(d) = v.declared {
        let base_ok = d.base == ty.base || (d.base.is_triple() && ty.base.is_triple());
        let array_ok = match (d.array, ty.array) {
            (None, None) => true,
            // `float[] x` fits any array parameter; the count is checked below.
            (Some(None), Some(_)) => true,
            (Some(Some(n)), Some(len)) => n == len,
            _ => false,
        };
        if !base_ok || !array_ok {
            return Err(mismatch(format!("the value is declared `{}`", d.name())));
        }
    }
    let per = scalars_per_element(ty.base);
    if per == 0 {
        return Err(mismatch("instance values of closure and struct parameters are not supported".into()));
    }
    let count = ty.array.unwrap_or(1) as usize;
    if v.value.len() != per * count {
        return Err(mismatch(format!("it needs {} values, found {}", per * count, v.value.len())));
    }
    let elem = |chunk: usize| -> Result<Literal, Diagnostic> {
        let r = chunk * per..(chunk + 1) * per;
        Ok(match ty.base {
            BaseType::Int => match &v.value {
                ParamValue::Ints(xs) => Literal::Int(xs[r.start]),
                _ => return Err(mismatch("an int parameter needs integers".into())),
            },
            BaseType::String => match &v.value {
                ParamValue::Strings(xs) => Literal::String(xs[r.start].clone()),
                _ => return Err(mismatch("a string parameter needs strings".into())),
            },
            base => {
                let Some(fs) = v.value.as_floats() else {
                    return Err(mismatch("a numeric parameter needs numbers".into()));
                };
                let s = &fs[r];
                match base {
                    BaseType::Float => Literal::Float(s[0]),
                    BaseType::Matrix => {
                        let mut mm = [0.0; 16];
                        mm.copy_from_slice(s);
                        Literal::Matrix(mm)
                    }
                    _ => Literal::Triple([s[0], s[1], s[2]]),
                }
            }
        })
    };
    if ty.array.is_some() {
        Ok(Literal::Aggregate((0..count).map(elem).collect::<Result<_, _>>()?))
    } else {
        elem(0)
    }
}
