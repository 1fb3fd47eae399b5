//! Embeds every `.osl`/`.h` file under `lib/` (and every `.group` file
//! under `groups/`) so the library works from an
//! installed binary with no source tree next to it.
use std::{env, fs, path::Path};

fn main() {
    let lib = Path::new(&env::var("CARGO_MANIFEST_DIR").unwrap()).join("lib");
    println!("cargo:rerun-if-changed={}", lib.display());
    let mut names: Vec<String> = fs::read_dir(&lib)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".osl") || n.ends_with(".h"))
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    let mut out = String::from(
        "/// (file name, contents) of every file in the shader library.\npub const SOURCES: &[(&str, &str)] = &[\n",
    );
    for n in &names {
        println!("cargo:rerun-if-changed={}", lib.join(n).display());
        out.push_str(&format!(
            "    ({n:?}, include_str!(concat!(env!(\"CARGO_MANIFEST_DIR\"), \"/lib/{n}\"))),\n"
        ));
    }
    out.push_str("];\n");
    // Library shader groups (`groups/*.group`), embedded the same way.
    let groups = Path::new(&env::var("CARGO_MANIFEST_DIR").unwrap()).join("groups");
    println!("cargo:rerun-if-changed={}", groups.display());
    let mut gnames: Vec<String> = fs::read_dir(&groups)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".group"))
                .collect()
        })
        .unwrap_or_default();
    gnames.sort();
    out.push_str("/// (file name, contents) of every shader group in the library.\npub const GROUPS: &[(&str, &str)] = &[\n");
    for n in &gnames {
        println!("cargo:rerun-if-changed={}", groups.join(n).display());
        out.push_str(&format!(
            "    ({n:?}, include_str!(concat!(env!(\"CARGO_MANIFEST_DIR\"), \"/groups/{n}\"))),\n"
        ));
    }
    out.push_str("];\n");
    fs::write(Path::new(&env::var("OUT_DIR").unwrap()).join("sources.rs"), out).unwrap();
}
