//! OSL's `printf`/`format` formatting: C conversions applied to OSL values.
//!
//! Each `%` conversion consumes one argument. Triples and matrices print
//! every component with the conversion, separated by single spaces, as OSL
//! does (`printf("%g", color(1,2,3))` prints `1 2 3`); arrays likewise
//! print every element. Supported: flags `-+ 0#`, width, precision, and
//! `d i o x X c f F e E g G s %`. A missing argument prints nothing; a
//! conversion of the wrong kind converts the value (int <-> float) or
//! prints it as `%s` would, so formatting never fails.

use super::value::Value;

#[derive(Default, Clone, Copy)]
struct Spec {
    left: bool,
    plus: bool,
    space: bool,
    zero: bool,
    alt: bool,
    width: usize,
    precision: Option<usize>,
    conv: char,
}

/// Formats `args` by the OSL format string `fmt`.
pub fn format_osl(fmt: &str, args: &[Value]) -> String {
    let mut out = String::new();
    let mut chars = fmt.chars().peekable();
    let mut next_arg = 0;
    while let Some(c) = chars.next() {
        if c != '%' {
            out.push(c);
            continue;
        }
        let mut spec = Spec::default();
        while let Some(&f) = chars.peek() {
            match f {
                '-' => spec.left = true,
                '+' => spec.plus = true,
                ' ' => spec.space = true,
                '0' => spec.zero = true,
                '#' => spec.alt = true,
                _ => break,
            }
            chars.next();
        }
        while let Some(d) = chars.peek().and_then(|c| c.to_digit(10)) {
            spec.width = (spec.width * 10 + d as usize).min(1000);
            chars.next();
        }
        if chars.peek() == Some(&'.') {
            chars.next();
            let mut p = 0usize;
            while let Some(d) = chars.peek().and_then(|c| c.to_digit(10)) {
                p = (p * 10 + d as usize).min(1000);
                chars.next();
            }
            spec.precision = Some(p);
        }
        // Length modifiers are accepted and ignored.
        while matches!(chars.peek(), Some('l' | 'h')) {
            chars.next();
        }
        let Some(conv) = chars.next() else {
            out.push('%');
            break;
        };
        if conv == '%' {
            out.push('%');
            continue;
        }
        spec.conv = conv;
        if let Some(arg) = args.get(next_arg) {
            format_value(&mut out, &spec, arg);
        }
        next_arg += 1;
    }
    out
}

fn format_value(out: &mut String, spec: &Spec, v: &Value) {
    let list = |out: &mut String, xs: &mut dyn Iterator<Item = Value>| {
        for (i, x) in xs.enumerate() {
            if i > 0 {
                out.push(' ');
            }
            format_value(out, spec, &x);
        }
    };
    match v {
        Value::Triple(t) => list(out, &mut t.iter().map(|x| Value::Float(*x))),
        Value::Matrix(m) => list(out, &mut m.iter().map(|x| Value::Float(*x))),
        Value::Aggregate(items) => list(out, &mut items.iter().cloned()),
        Value::Int(i) => out.push_str(&pad(spec, &format_int(spec, i64::from(*i)), true)),
        Value::Float(f) => {
            let body = match spec.conv {
                'd' | 'i' | 'o' | 'x' | 'X' | 'c' => format_int(spec, *f as i64),
                's' => format_float(&Spec { conv: 'g', ..*spec }, *f),
                _ => format_float(spec, *f),
            };
            out.push_str(&pad(spec, &body, true));
        }
        Value::String(s) => {
            let s = match spec.precision {
                Some(p) => s.chars().take(p).collect(),
                None => s.clone(),
            };
            out.push_str(&pad(spec, &s, false));
        }
        Value::Closure(c) => {
            let s = format!(
                "closure(emission {:?} sigma_a {:?} sigma_s {:?})",
                c.emission,
                c.sigma_a,
                c.sigma_s()
            );
            out.push_str(&pad(spec, &s, false));
        }
    }
}

fn sign_prefix(spec: &Spec, negative: bool) -> &'static str {
    if negative {
        "-"
    } else if spec.plus {
        "+"
    } else if spec.space {
        " "
    } else {
        ""
    }
}

fn format_int(spec: &Spec, i: i64) -> String {
    match spec.conv {
        'x' => format!("{}{:x}", if spec.alt && i != 0 { "0x" } else { "" }, i as u32),
        'X' => format!("{}{:X}", if spec.alt && i != 0 { "0X" } else { "" }, i as u32),
        'o' => format!("{}{:o}", if spec.alt { "0" } else { "" }, i as u32),
        'c' => char::from_u32(i as u32).map(String::from).unwrap_or_default(),
        'f' | 'F' | 'e' | 'E' | 'g' | 'G' => format_float(spec, i as f32),
        _ => {
            let digits = i.unsigned_abs().to_string();
            let digits = match spec.precision {
                Some(p) if digits.len() < p => format!("{}{digits}", "0".repeat(p - digits.len())),
                _ => digits,
            };
            format!("{}{digits}", sign_prefix(spec, i < 0))
        }
    }
}

/// `%e` body for a finite non-negative value: `d.ddde+XX`.
fn exp_form(x: f64, prec: usize, upper: bool) -> String {
    let s = format!("{x:.prec$e}");
    let (mant, exp) = s.split_once('e').unwrap_or((&s, "0"));
    let e: i32 = exp.parse().unwrap_or(0);
    let es =
        format!("{}{}{:02}", if upper { 'E' } else { 'e' }, if e < 0 { '-' } else { '+' }, e.unsigned_abs());
    format!("{mant}{es}")
}

fn strip_zeros(s: &str) -> String {
    if !s.contains('.') {
        return s.to_string();
    }
    let (mant, exp) = match s.find(['e', 'E']) {
        Some(i) => (&s[..i], &s[i..]),
        None => (s, ""),
    };
    let mant = mant.trim_end_matches('0').trim_end_matches('.');
    format!("{mant}{exp}")
}

fn format_float(spec: &Spec, f: f32) -> String {
    let neg = f.is_sign_negative() && !f.is_nan();
    let x = f64::from(f).abs();
    let upper = spec.conv.is_ascii_uppercase();
    let body = if f.is_nan() {
        "nan".to_string()
    } else if f.is_infinite() {
        "inf".to_string()
    } else {
        match spec.conv {
            'e' | 'E' => exp_form(x, spec.precision.unwrap_or(6), upper),
            'g' | 'G' => {
                let p = spec.precision.unwrap_or(6).max(1);
                // The exponent after rounding to p significant digits.
                let e = if x == 0.0 {
                    0
                } else {
                    let s = format!("{x:.prec$e}", prec = p - 1);
                    s.split_once('e').and_then(|(_, e)| e.parse::<i32>().ok()).unwrap_or(0)
                };
                let s = if e < -4 || e >= p as i32 {
                    exp_form(x, p - 1, upper)
                } else {
                    let prec = (p as i32 - 1 - e).max(0) as usize;
                    format!("{x:.prec$}")
                };
                if spec.alt { s } else { strip_zeros(&s) }
            }
            _ => format!("{x:.prec$}", prec = spec.precision.unwrap_or(6)),
        }
    };
    let body = if upper { body.to_uppercase() } else { body };
    format!("{}{body}", sign_prefix(spec, neg))
}

/// Applies the width: left-justified, zero-padded (numbers, after the
/// sign) or space-padded.
fn pad(spec: &Spec, body: &str, numeric: bool) -> String {
    let len = body.chars().count();
    if len >= spec.width {
        return body.to_string();
    }
    let fill = spec.width - len;
    if spec.left {
        format!("{body}{}", " ".repeat(fill))
    } else if spec.zero && numeric && !body.contains(['n', 'i', 'N', 'I']) {
        let sign_len = body.chars().take_while(|c| matches!(c, '-' | '+' | ' ')).count();
        let (sign, digits) = body.split_at(sign_len);
        format!("{sign}{}{digits}", "0".repeat(fill))
    } else {
        format!("{}{body}", " ".repeat(fill))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn c_conversions() {
        let f = |fmt: &str, v: Value| format_osl(fmt, &[v]);
        assert_eq!(f("%d", Value::Int(-42)), "-42");
        assert_eq!(f("%5d|", Value::Int(42)), "   42|");
        assert_eq!(f("%-5d|", Value::Int(42)), "42   |");
        assert_eq!(f("%05d", Value::Int(-42)), "-0042");
        assert_eq!(f("%x", Value::Int(255)), "ff");
        assert_eq!(f("%f", Value::Float(1.5)), "1.500000");
        assert_eq!(f("%.2f", Value::Float(-0.125)), "-0.12");
        assert_eq!(f("%e", Value::Float(1234.5)), "1.234500e+03");
        assert_eq!(f("%g", Value::Float(0.5)), "0.5");
        assert_eq!(f("%g", Value::Float(100000.0)), "100000");
        assert_eq!(f("%g", Value::Float(1000000.0)), "1e+06");
        assert_eq!(f("%g", Value::Float(0.0001)), "0.0001");
        assert_eq!(f("%g", Value::Float(0.00001)), "1e-05");
        assert_eq!(f("%.3g", Value::Float(1.23456)), "1.23");
        assert_eq!(f("%s!", Value::String("hi".into())), "hi!");
        assert_eq!(f("100%%", Value::Int(0)), "100%");
    }

    #[test]
    fn triples_print_each_component() {
        assert_eq!(format_osl("P = %g\n", &[Value::Triple([1.0, 0.5, -2.0])]), "P = 1 0.5 -2\n");
        assert_eq!(format_osl("%d %d", &[Value::Int(1)]), "1 ");
    }
}
