//! Frame tokens in a scene's paths: one scene file describes a sequence,
//! and each frame reads its own volume files, textures and meshes and
//! writes its own images.
//!
//! Tokens, as Houdini and most farm tools spell them:
//! - `$F`: the frame number, unpadded (`7`, `-3`);
//! - `$F2` .. `$F6`: zero-padded to that many characters, the sign
//!   included (`$F4`: `0007`, `-003`);
//! - a run of `#`: padded to the number of `#` (`####`: `0007`).
//!
//! Any other `$F<digit>` is an error, so a typo never silently names a
//! file. A path without tokens is the same for every frame; a path with
//! tokens and no frame set is an error naming the path.

/// Whether `path` holds a frame token.
pub fn has_frame_tokens(path: &str) -> bool {
    path.contains("$F") || path.contains('#')
}

/// `path` with its frame tokens replaced by `frame`.
pub fn resolve(path: &str, frame: Option<i64>) -> Result<String, String> {
    if !has_frame_tokens(path) {
        return Ok(path.to_string());
    }
    let Some(f) = frame else {
        return Err(format!(
            "`{path}` has frame tokens but no frame is set (pass --frame N or set [render] frame)"
        ));
    };
    let pad = |width: usize| format!("{f:0width$}");
    let mut out = String::with_capacity(path.len() + 8);
    let mut rest = path;
    while let Some(c) = rest.chars().next() {
        if let Some(after) = rest.strip_prefix("$F") {
            match after.chars().next() {
                Some(d @ '2'..='6') => {
                    out += &pad(d as usize - '0' as usize);
                    rest = &after[1..];
                }
                Some(d) if d.is_ascii_digit() => {
                    return Err(format!("bad frame token `$F{d}` in `{path}` (expected $F or $F2..$F6)"));
                }
                _ => {
                    out += &f.to_string();
                    rest = after;
                }
            }
        } else if c == '#' {
            let n = rest.len() - rest.trim_start_matches('#').len();
            out += &pad(n);
            rest = &rest[n..];
        } else {
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_resolve_to_the_frame() {
        let r = |p: &str, f: i64| resolve(p, Some(f)).unwrap();
        assert_eq!(r("smoke.$F.vdb", 7), "smoke.7.vdb");
        assert_eq!(r("smoke.$F4.vdb", 7), "smoke.0007.vdb");
        assert_eq!(r("smoke.$F2.vdb", 123), "smoke.123.vdb");
        assert_eq!(r("smoke.$F6.vdb", -3), "smoke.-00003.vdb");
        assert_eq!(r("fire.####.f3d", 42), "fire.0042.f3d");
        assert_eq!(r("a#b##c", 5), "a5b05c");
        assert_eq!(r("$F$F3/x.$Fy", 9), "9009/x.9y");
        assert_eq!(r("plain/path.vdb", 9), "plain/path.vdb");
        assert_eq!(resolve("plain.vdb", None).unwrap(), "plain.vdb");
    }

    #[test]
    fn bad_tokens_and_missing_frames_are_errors() {
        let e = resolve("smoke.$F9.vdb", Some(1)).unwrap_err();
        assert!(e.contains("`$F9`") && e.contains("smoke.$F9.vdb"), "{e}");
        assert!(resolve("smoke.$F1.vdb", Some(1)).is_err());
        let e = resolve("fire.####.f3d", None).unwrap_err();
        assert!(e.contains("no frame is set") && e.contains("fire.####.f3d"), "{e}");
    }
}
