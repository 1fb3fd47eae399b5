//! The text form of shader groups (`.group` files), after OSL's serialized
//! groups:
//!
//! ```text
//! # fog: fBm density into the root illumination shader
//! param float scale 20.0 ;
//! param color tint 0.8 0.7 0.6 ;
//! param float ramp[] 0 0.5 1 ;
//! param string mode "perlin" ;
//! shader fbm_fog noise1 ;
//! shader root_volume root ;
//! connect noise1.density root.density ;
//! ```
//!
//! - A statement ends at `;` or at the end of its line; `#` starts a
//!   comment that runs to the end of the line. Empty statements are fine.
//! - `param TYPE NAME VALUE...` gives an instance value to the NEXT
//!   `shader` statement. `TYPE` is `int float color point vector normal
//!   matrix string`, optionally with `[]` or `[N]` (on the type or on the
//!   name). Values are numbers, or double-quoted strings (with `\"`, `\\`,
//!   `\n`, `\t` escapes) for `string`. The count must be exact: 1 per int,
//!   float or string, 3 per triple, 16 per matrix (row-major), times the
//!   array length (any positive number of elements for `[]`).
//! - `shader SHADER LAYER` adds a layer; `SHADER` is a library name or a
//!   path to a `.osl` file (quoted if it has spaces).
//! - `connect A.OUT B.IN` connects output `OUT` of layer `A` to input `IN`
//!   of a LATER layer `B`.
//!
//! What the text alone can tell is checked here ([`check_structure`]):
//! unknown statements, malformed values, duplicate layer names, missing
//! layers, connections that do not go downstream, instance values with no
//! layer after them. Parameters and types are checked by the linker,
//! which knows the shaders.

use super::model::{Connection, DeclaredType, InstanceValue, Layer, ParamValue, ShaderGroup};
use nimbus_lang_front::diagnostics::Diagnostic;
use nimbus_lang_front::span::{FileId, SourceMap, Span};
use nimbus_lang_front::types::BaseType;

/// Parses the group text of file `file` (already in `sm`). The group is
/// named after the file (without folder and extension). Returns the group
/// when there is no error, and every diagnostic found.
pub fn parse(sm: &SourceMap, file: FileId) -> (Option<ShaderGroup>, Vec<Diagnostic>) {
    let f = sm.file(file);
    let text = f.text.as_str();
    let mut diags = Vec::new();
    let name = std::path::Path::new(&f.name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| f.name.clone());
    let mut group = ShaderGroup { name, span: sm.span(file, 0, text.len()), ..ShaderGroup::default() };
    let mut pending: Vec<InstanceValue> = Vec::new();
    for stmt in statements(sm, file, &mut diags) {
        let Some((Tok::Word(head), head_span)) = stmt.first().cloned() else {
            if let Some((_, s)) = stmt.first() {
                diags.push(
                    Diagnostic::error("expected a statement, found a string", *s)
                        .with_help("statements are `param`, `shader` and `connect`"),
                );
            }
            continue;
        };
        let span = head_span.to(stmt.last().map(|t| t.1).unwrap_or(head_span));
        let args = &stmt[1..];
        match head.as_str() {
            "param" => {
                if let Some(v) = parse_param(args, span, &mut diags) {
                    pending.push(v);
                }
            }
            "shader" => {
                let words: Vec<(String, Span)> = args
                    .iter()
                    .map(|(t, s)| match t {
                        Tok::Word(w) | Tok::Str(w) => (w.clone(), *s),
                    })
                    .collect();
                if words.len() != 2 {
                    diags.push(
                        Diagnostic::error(
                            format!("`shader` takes a shader and a layer name, found {} words", words.len()),
                            span,
                        )
                        .with_help("write `shader SHADER LAYER ;`, e.g. `shader fbm_fog noise1 ;`"),
                    );
                    pending.clear();
                    continue;
                }
                if !is_ident(&words[1].0) {
                    diags.push(
                        Diagnostic::error(format!("`{}` is not a valid layer name", words[1].0), words[1].1)
                            .with_label_text("expected letters, digits and `_`"),
                    );
                }
                group.layers.push(Layer {
                    shader: words[0].0.clone(),
                    name: words[1].0.clone(),
                    values: std::mem::take(&mut pending),
                    span,
                });
            }
            "connect" => {
                if let Some(c) = parse_connect(args, span, &mut diags) {
                    group.connections.push(c);
                }
            }
            other => {
                diags.push(
                    Diagnostic::error(format!("unknown statement `{other}`"), head_span)
                        .with_label_text("not a group statement")
                        .with_help("statements are `param`, `shader` and `connect`"),
                );
            }
        }
    }
    for v in &pending {
        diags.push(
            Diagnostic::error(format!("instance value for `{}` has no `shader` after it", v.param), v.span)
                .with_help("a `param` statement sets a parameter of the next `shader` statement"),
        );
    }
    diags.extend(check_structure(&group));
    let ok = !diags.iter().any(Diagnostic::is_error);
    (ok.then_some(group), diags)
}

/// Checks what a group's structure alone determines (see the module docs).
/// The linker runs it too, for groups built in code.
pub fn check_structure(group: &ShaderGroup) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    if group.layers.is_empty() {
        diags.push(
            Diagnostic::error(format!("group `{}` has no layers", group.name), group.span)
                .with_help("add `shader SHADER LAYER ;` statements; the last layer is the root"),
        );
    }
    for (i, layer) in group.layers.iter().enumerate() {
        if layer.shader.is_empty() || layer.name.is_empty() {
            diags.push(
                Diagnostic::error(format!("layer {} has no shader or no name", i + 1), layer.span).with_help(
                    "every layer needs a shader and a layer name (and instance values follow its layer)",
                ),
            );
        }
        if let Some(first) = group.layers[..i].iter().find(|l| l.name == layer.name) {
            diags.push(
                Diagnostic::error(format!("duplicate layer name `{}`", layer.name), layer.span)
                    .with_label_text("defined again here")
                    .with_secondary(first.span, "first defined here"),
            );
        }
        for (j, v) in layer.values.iter().enumerate() {
            if let Some(first) = layer.values[..j].iter().find(|w| w.param == v.param) {
                diags.push(
                    Diagnostic::error(
                        format!("two instance values for `{}.{}`", layer.name, v.param),
                        v.span,
                    )
                    .with_label_text("set again here")
                    .with_secondary(first.span, "first set here"),
                );
            }
        }
    }
    for (k, c) in group.connections.iter().enumerate() {
        let src = group.layer_index(&c.src_layer);
        let dst = group.layer_index(&c.dst_layer);
        for (name, idx) in [(&c.src_layer, src), (&c.dst_layer, dst)] {
            if idx.is_none() {
                diags.push(
                    Diagnostic::error(format!("no layer named `{name}`"), c.span)
                        .with_label_text("in this connection")
                        .with_help(layer_names_help(group)),
                );
            }
        }
        if c.src_param.is_empty() || c.dst_param.is_empty() {
            diags.push(
                Diagnostic::error("a connection needs `LAYER.PARAM` on both sides", c.span)
                    .with_help("write `connect SRC.OUTPUT DST.INPUT ;`"),
            );
        }
        if let (Some(s), Some(d)) = (src, dst) {
            if s == d {
                diags.push(
                    Diagnostic::error(format!("layer `{}` is connected to itself", c.src_layer), c.span)
                        .with_label_text("a connection cycle")
                        .with_help("a connection goes from an upstream layer to a later one"),
                );
            } else if s > d {
                diags.push(
                    Diagnostic::error(
                        format!("layer `{}` is not upstream of layer `{}`", c.src_layer, c.dst_layer),
                        c.span,
                    )
                    .with_label_text("connects a later layer into an earlier one")
                    .with_secondary(group.layers[d].span, format!("`{}` is declared here", c.dst_layer))
                    .with_help(
                        "OSL requires upstream layers first: declare the source layer before the layer it \
                         feeds (this also rules out cycles)",
                    ),
                );
            }
        }
        if let Some(first) = group.connections[..k]
            .iter()
            .find(|o| o.dst_layer == c.dst_layer && o.dst_param == c.dst_param && !c.dst_param.is_empty())
        {
            diags.push(
                Diagnostic::error(format!("`{}.{}` is connected twice", c.dst_layer, c.dst_param), c.span)
                    .with_label_text("second connection")
                    .with_secondary(first.span, "first connection"),
            );
        }
    }
    diags
}

fn layer_names_help(group: &ShaderGroup) -> String {
    if group.layers.is_empty() {
        return "the group has no layers yet; connections come after the `shader` statements".into();
    }
    let names: Vec<String> = group.layers.iter().map(|l| format!("`{}`", l.name)).collect();
    format!("the layers are {}", names.join(", "))
}

fn is_ident(s: &str) -> bool {
    let mut cs = s.chars();
    matches!(cs.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && cs.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Word(String),
    Str(String),
}

/// Splits the file into statements of tokens with spans.
fn statements(sm: &SourceMap, file: FileId, diags: &mut Vec<Diagnostic>) -> Vec<Vec<(Tok, Span)>> {
    let text = sm.file(file).text.as_str();
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut cur: Vec<(Tok, Span)> = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        match c {
            b'\n' | b';' => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
                i += 1;
            }
            b'#' => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            _ if c.is_ascii_whitespace() => i += 1,
            b'"' => {
                let start = i;
                i += 1;
                let mut s = String::new();
                let mut closed = false;
                while i < bytes.len() && bytes[i] != b'\n' {
                    let ch = text[i..].chars().next().unwrap_or('\0');
                    if ch == '"' {
                        closed = true;
                        i += 1;
                        break;
                    }
                    if ch == '\\' && i + 1 < bytes.len() {
                        let e = text[i + 1..].chars().next().unwrap_or('\0');
                        s.push(match e {
                            'n' => '\n',
                            't' => '\t',
                            other => other,
                        });
                        i += 1 + e.len_utf8();
                        continue;
                    }
                    s.push(ch);
                    i += ch.len_utf8();
                }
                let span = sm.span(file, start, i);
                if !closed {
                    diags.push(
                        Diagnostic::error("unterminated string", span)
                            .with_label_text("this string has no closing `\"` on its line"),
                    );
                }
                cur.push((Tok::Str(s), span));
            }
            _ => {
                let start = i;
                while i < bytes.len() {
                    let b = bytes[i];
                    if b.is_ascii_whitespace() || b == b';' || b == b'#' || b == b'"' {
                        break;
                    }
                    i += 1;
                }
                // `i` stops on an ASCII byte or the end, so it is a char boundary.
                cur.push((Tok::Word(text[start..i].to_string()), sm.span(file, start, i)));
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Splits `name[...]` into the name and its array suffix (`None`: no
/// suffix; `Some(None)`: `[]`; `Some(Some(n))`: `[n]`). `Err` for a
/// malformed suffix.
fn split_array(word: &str) -> Result<(&str, Option<Option<u32>>), ()> {
    let Some(open) = word.find('[') else { return Ok((word, None)) };
    let inner = word[open + 1..].strip_suffix(']').ok_or(())?;
    if inner.is_empty() {
        return Ok((&word[..open], Some(None)));
    }
    match inner.parse::<u32>() {
        Ok(n) if n > 0 => Ok((&word[..open], Some(Some(n)))),
        _ => Err(()),
    }
}

fn parse_param(args: &[(Tok, Span)], span: Span, diags: &mut Vec<Diagnostic>) -> Option<InstanceValue> {
    let usage = "write `param TYPE NAME VALUE... ;`, e.g. `param float scale 20.0 ;`";
    let (Some((Tok::Word(ty_word), ty_span)), Some((Tok::Word(name_word), name_span))) =
        (args.first(), args.get(1))
    else {
        diags.push(Diagnostic::error("`param` needs a type, a name and values", span).with_help(usage));
        return None;
    };
    let bad_suffix = |s: Span, diags: &mut Vec<Diagnostic>| {
        diags
            .push(Diagnostic::error("malformed array suffix", s).with_help("write `[]` or `[N]` with N > 0"));
    };
    let Ok((ty_name, ty_array)) = split_array(ty_word) else {
        bad_suffix(*ty_span, diags);
        return None;
    };
    let Ok((name, name_array)) = split_array(name_word) else {
        bad_suffix(*name_span, diags);
        return None;
    };
    let Some(base) = BaseType::from_name(ty_name).filter(|b| *b != BaseType::Void) else {
        let help = if ty_name.starts_with("closure") || ty_name == "struct" {
            "instance values of closure and struct parameters are not supported"
        } else {
            "the types are int, float, color, point, vector, normal, matrix and string"
        };
        diags
            .push(Diagnostic::error(format!("unknown parameter type `{ty_name}`"), *ty_span).with_help(help));
        return None;
    };
    if ty_array.is_some() && name_array.is_some() {
        diags.push(Diagnostic::error("the array suffix is given twice", *name_span));
        return None;
    }
    if !is_ident(name) {
        diags.push(
            Diagnostic::error(format!("`{name}` is not a valid parameter name"), *name_span)
                .with_help("connections and values apply to whole parameters, not components"),
        );
        return None;
    }
    let declared = DeclaredType { base, array: ty_array.or(name_array) };
    let vals = &args[2..];
    let per = match base {
        BaseType::Color | BaseType::Point | BaseType::Vector | BaseType::Normal => 3,
        BaseType::Matrix => 16,
        _ => 1,
    };
    let value = if base == BaseType::String {
        let mut out = Vec::new();
        for (t, s) in vals {
            match t {
                Tok::Str(v) => out.push(v.clone()),
                Tok::Word(w) => {
                    diags.push(
                        Diagnostic::error(format!("expected a quoted string, found `{w}`"), *s)
                            .with_help(format!("write `\"{w}\"`")),
                    );
                    return None;
                }
            }
        }
        ParamValue::Strings(out)
    } else {
        let mut ints = Vec::new();
        let mut floats = Vec::new();
        let mut all_int = true;
        for (t, s) in vals {
            let w = match t {
                Tok::Word(w) => w,
                Tok::Str(v) => {
                    diags.push(
                        Diagnostic::error(
                            format!(
                                "expected a number for `{} {name}`, found the string \"{v}\"",
                                declared.name()
                            ),
                            *s,
                        )
                        .with_label_text("not a number"),
                    );
                    return None;
                }
            };
            if let Ok(i) = w.parse::<i32>() {
                ints.push(i);
                floats.push(i as f32);
            } else if let Ok(f) = w.parse::<f32>() {
                if base == BaseType::Int {
                    diags.push(
                        Diagnostic::error(format!("expected an integer for `int {name}`, found `{w}`"), *s)
                            .with_label_text("not an integer"),
                    );
                    return None;
                }
                all_int = false;
                floats.push(f);
            } else {
                diags.push(
                    Diagnostic::error(format!("expected a number, found `{w}`"), *s)
                        .with_label_text("not a number"),
                );
                return None;
            }
        }
        if all_int { ParamValue::Ints(ints) } else { ParamValue::Floats(floats) }
    };
    let n = value.len();
    let want = match declared.array {
        None => Some(per),
        Some(Some(len)) => Some(per * len as usize),
        Some(None) => None,
    };
    let ok = match want {
        Some(w) => n == w,
        None => n > 0 && n % per == 0,
    };
    if !ok {
        let what = match want {
            Some(w) => format!("{w} value{}", if w == 1 { "" } else { "s" }),
            None if per == 1 => "at least one value".to_string(),
            None => format!("a positive multiple of {per} values"),
        };
        diags.push(
            Diagnostic::error(format!("`{} {name}` needs {what}, found {n}", declared.name()), span)
                .with_label_text("wrong number of values"),
        );
        return None;
    }
    Some(InstanceValue { param: name.to_string(), declared: Some(declared), value, span })
}

fn parse_connect(args: &[(Tok, Span)], span: Span, diags: &mut Vec<Diagnostic>) -> Option<Connection> {
    let usage = "write `connect SRC.OUTPUT DST.INPUT ;`";
    if args.len() != 2 {
        diags.push(
            Diagnostic::error(format!("`connect` takes two `LAYER.PARAM` names, found {}", args.len()), span)
                .with_help(usage),
        );
        return None;
    }
    let mut ends = Vec::new();
    for (t, s) in args {
        let w = match t {
            Tok::Word(w) | Tok::Str(w) => w,
        };
        match w.split_once('.') {
            Some((l, p)) if is_ident(l) && is_ident(p) => ends.push((l.to_string(), p.to_string())),
            Some((l, p)) if is_ident(l) && p.contains(['[', '.']) => {
                diags.push(
                    Diagnostic::error(format!("cannot connect a component or element: `{w}`"), *s).with_help(
                        "Nimbus connects whole parameters; add a node that extracts the component",
                    ),
                );
                return None;
            }
            _ => {
                diags.push(
                    Diagnostic::error(format!("expected `LAYER.PARAM`, found `{w}`"), *s).with_help(usage),
                );
                return None;
            }
        }
    }
    let (dst_layer, dst_param) = ends.pop()?;
    let (src_layer, src_param) = ends.pop()?;
    Some(Connection { src_layer, src_param, dst_layer, dst_param, span })
}
