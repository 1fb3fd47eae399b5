//! The pictures of `docs/shaders.md` are complete and renderable, without
//! rendering them in full (that is `scripts/render_doc_pictures.sh`, minutes
//! of work):
//!
//! - every image the guide links exists under `docs/images/`, is a PNG, and
//!   has alt text; the images total at most 3.5 MiB (3 MiB until the
//!   Cycles side by side of docs/side_by_side.md added its three);
//! - every scene `docs/pictures/NAME.toml` loads (scene, group, shader
//!   compile, fields) and renders at 8x8 and 1 spp without NaN/Inf, and it
//!   writes `docs/images/NAME.png`, which the guide links;
//! - every library shader that is a volume or a pattern node
//!   (`shaders/lib/*.osl` declaring `volume` or `shader`) has a picture
//!   named after it, linked in the guide;
//! - the multiple-scattering strip of section 5 has its pictures.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use nimbus_runtime::build::{Overrides, load};
use nimbus_runtime::render::{Silent, render};

fn repo() -> PathBuf {
    nimbus_tests::repo()
}

fn files_with_ext(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().and_then(|e| e.to_str()) == Some(ext))
        .collect();
    v.sort();
    v
}

fn stem(p: &Path) -> String {
    p.file_stem().unwrap().to_string_lossy().into_owned()
}

/// `(alt, target)` of every markdown image `![alt](target)` in `text`.
fn image_links(text: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("![") {
        rest = &rest[i + 2..];
        let Some(close) = rest.find("](") else { break };
        let alt = rest[..close].to_string();
        let after = &rest[close + 2..];
        let Some(end) = after.find(')') else { break };
        out.push((alt, after[..end].to_string()));
        rest = &after[end..];
    }
    out
}

/// The names of the images linked from docs/shaders.md, checking each link.
fn linked_images() -> BTreeSet<String> {
    let doc = std::fs::read_to_string(repo().join("docs/shaders.md")).unwrap();
    let links = image_links(&doc);
    assert!(links.len() >= 20, "only {} image links in docs/shaders.md", links.len());
    let mut names = BTreeSet::new();
    for (alt, target) in links {
        assert!(alt.trim().len() >= 10, "image {target}: alt text {alt:?} says too little");
        let name = target
            .strip_prefix("images/")
            .and_then(|n| n.strip_suffix(".png"))
            .unwrap_or_else(|| panic!("image link {target}: pictures live in docs/images/ as PNG"));
        let path = repo().join("docs").join(&target);
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{target} is linked but missing: {e}"));
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{target} is not a PNG");
        names.insert(name.to_string());
    }
    names
}

#[test]
fn every_linked_image_exists_and_the_images_stay_small() {
    linked_images();
    let total: u64 = files_with_ext(&repo().join("docs/images"), "png")
        .iter()
        .map(|p| std::fs::metadata(p).unwrap().len())
        .sum();
    assert!(total <= 7 << 19, "docs/images/ holds {total} bytes of PNG; keep it under 3.5 MiB");
}

#[test]
fn every_picture_scene_loads_renders_tiny_and_is_linked() {
    let linked = linked_images();
    let images = repo().join("docs/images").canonicalize().unwrap();
    let scenes = files_with_ext(&repo().join("docs/pictures"), "toml");
    assert!(scenes.len() >= 20, "{scenes:?}");
    for scene in &scenes {
        let name = stem(scene);
        let ov = Overrides { spp: Some(1), resolution: Some((8, 8)), threads: Some(2), ..Default::default() };
        let mut sc = load(scene, &ov).unwrap_or_else(|e| panic!("{e}"));
        // The script relies on each scene writing its own picture.
        let png = sc.settings.png.take().unwrap_or_else(|| panic!("{name}.toml: no [output] png"));
        assert_eq!(png.file_name().unwrap(), format!("{name}.png").as_str(), "{name}.toml: [output] png");
        assert_eq!(
            png.parent().unwrap().canonicalize().unwrap(),
            images,
            "{name}.toml: png outside docs/images/"
        );
        assert!(sc.settings.exr.is_none(), "{name}.toml: the docs need only the PNG");
        let (film, stats) = render(&sc, &Silent, &AtomicBool::new(false)).unwrap();
        assert_eq!(stats.nan_samples, 0, "{name}: NaN/Inf samples");
        let m = film.mean_rgb();
        assert!(m.iter().all(|c| c.is_finite() && *c >= 0.0), "{name}: mean {m:?}");
        assert!(
            linked.contains(&name),
            "docs/images/{name}.png is rendered but docs/shaders.md never shows it"
        );
    }
}

/// The kind keyword a library shader file declares (`volume`, `shader`,
/// `surface`), from the first line that starts with one.
fn shader_kind(src: &str) -> Option<&'static str> {
    src.lines().find_map(|l| {
        let first = l.split_whitespace().next()?;
        ["volume", "shader", "surface"].into_iter().find(|k| *k == first)
    })
}

#[test]
fn every_library_volume_and_pattern_shader_has_a_picture() {
    let linked = linked_images();
    let scenes: BTreeSet<String> =
        files_with_ext(&repo().join("docs/pictures"), "toml").iter().map(|p| stem(p)).collect();
    let mut shown = 0;
    for osl in files_with_ext(&nimbus_tests::shader_library(), "osl") {
        let src = std::fs::read_to_string(&osl).unwrap();
        let name = stem(&osl);
        match shader_kind(&src) {
            Some("volume" | "shader") => {
                assert!(scenes.contains(&name), "library shader {name} has no docs/pictures/{name}.toml");
                assert!(
                    linked.contains(&name),
                    "library shader {name}: docs/shaders.md shows no images/{name}.png"
                );
                shown += 1;
            }
            Some(_) => {}
            None => panic!("{}: declares no shader", osl.display()),
        }
    }
    assert!(shown >= 14, "only {shown} library shaders found");
    // Section 5's strip: single scattering, N = 2/4/8, a, b and c each lower
    // and higher, beside brute force (the root_volume picture).
    for name in
        ["ms_off", "ms_n2", "ms_n4", "ms_n8", "ms_a025", "ms_a075", "ms_b025", "ms_b075", "ms_c01", "ms_c09"]
    {
        assert!(linked.contains(name), "the MS strip lacks images/{name}.png");
    }
}

#[test]
fn image_links_are_found_with_their_alt_text() {
    let links = image_links("a ![one alt](images/a.png) b\n![](x.png) ![t](images/c.png)");
    let want: Vec<(String, String)> = vec![
        ("one alt".into(), "images/a.png".into()),
        ("".into(), "x.png".into()),
        ("t".into(), "images/c.png".into()),
    ];
    assert_eq!(links, want);
    assert_eq!(shader_kind("// volume x\nshader billow\n"), Some("shader"));
    assert_eq!(shader_kind("#include \"a.h\"\nvolume\nroot_volume(\n"), Some("volume"));
    assert_eq!(shader_kind("float f() {}"), None);
}
