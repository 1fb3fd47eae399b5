//! `nimbus info FILE [--json] [--load]`: the fields of a .f3d / .vdb / .raw
//! volume file, from its directory (no voxels read unless `--load`); for a
//! USD stage, what Nimbus reads from it at `--frame` (each light, surface
//! and volume with its prim, and what is not rendered), and with `--json`
//! the scene document as well.

use std::path::PathBuf;
use std::process::ExitCode;

use nimbus_runtime::info::FieldInfo;
use nimbus_runtime::io;

#[derive(clap::Args)]
pub struct Args {
    /// The volume file (.f3d, .vdb, or .raw with its .json sidecar), or a
    /// USD stage (.usd, .usda, .usdc, .usdz).
    pub file: PathBuf,
    /// A stage: the frame (time code) to read it at.
    #[arg(long, allow_hyphen_values = true)]
    pub frame: Option<i64>,
    /// Print JSON (an array of fields) instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Load every field's voxels (validating them) and report memory.
    #[arg(long)]
    pub load: bool,
}

pub fn run(args: Args) -> ExitCode {
    if nimbus_usd::is_stage(&args.file) {
        return stage(&args);
    }
    let file = match io::open(&args.file) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("nimbus info: {e}");
            return ExitCode::FAILURE;
        }
    };
    if args.load {
        for i in 0..file.fields().len() {
            if let Err(e) = file.load_index(i) {
                eprintln!("nimbus info: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    if args.json {
        match nimbus::volume::info_json(&file) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("nimbus info: {e}");
                return ExitCode::FAILURE;
            }
        }
    } else {
        let fields = nimbus::volume::info(&file);
        print!("{}", table(&args.file, file.format().name(), &fields));
    }
    ExitCode::SUCCESS
}

fn human_bytes(b: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 { format!("{b} B") } else { format!("{v:.1} {}", UNITS[u]) }
}

fn fmt3(v: [f64; 3]) -> String {
    format!("({:.4}, {:.4}, {:.4})", v[0], v[1], v[2])
}

/// The readable table: one header line, then one row per field.
fn table(path: &std::path::Path, format: &str, fields: &[FieldInfo]) -> String {
    let mut rows = vec![[
        "field".to_string(),
        "layout".into(),
        "type".into(),
        "bits".into(),
        "resolution".into(),
        "active voxels".into(),
        "mapping".into(),
        "world bounds".into(),
        "memory".into(),
    ]];
    for f in fields {
        let kind = match f.block_order {
            Some(o) => format!("{:?} {}^3", f.kind, 1u32 << o).to_lowercase(),
            None => format!("{:?}", f.kind).to_lowercase(),
        };
        let ty = if f.components == 1 { "scalar" } else { "vector" };
        let mut mapping = f.mapping.kind.trim_end_matches("FieldMapping").to_lowercase();
        if let Some(z) = &f.mapping.z_distribution {
            mapping = format!("{mapping} ({z})");
        }
        if f.mapping.time_samples.len() > 1 {
            mapping = format!("{mapping}, {} times", f.mapping.time_samples.len());
        }
        let r = f.resolution;
        rows.push([
            format!("{}:{}", f.name, f.attribute),
            kind,
            ty.into(),
            format!("{} ({})", f.bit_depth, f.precision.name()),
            format!("{}x{}x{}", r[0], r[1], r[2]),
            f.active_voxels.to_string(),
            mapping,
            format!("{} .. {}", fmt3(f.world_bounds_min), fmt3(f.world_bounds_max)),
            f.memory_bytes.map_or("not loaded".into(), human_bytes),
        ]);
    }
    let mut width = [0usize; 9];
    for row in &rows {
        for (w, c) in width.iter_mut().zip(row) {
            *w = (*w).max(c.chars().count());
        }
    }
    let mut out = format!(
        "{}: {format}, {} field{}\n",
        path.display(),
        fields.len(),
        if fields.len() == 1 { "" } else { "s" }
    );
    for row in &rows {
        let cells: Vec<String> = row.iter().zip(width).map(|(c, w)| format!("{c:<w$}")).collect();
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
    }
    out
}

/// What a stage holds for Nimbus.
fn stage(args: &Args) -> ExitCode {
    let req = nimbus_usd::Request { frame: args.frame, resolution: None };
    let t = match nimbus_usd::translate(&args.file, req) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("nimbus info: {e}");
            return ExitCode::FAILURE;
        }
    };
    if args.json {
        let entries: Vec<serde_json::Value> = t
            .origins
            .iter()
            .map(|o| serde_json::json!({ "array": o.array, "index": o.index, "prim": o.prim }))
            .collect();
        let doc = serde_json::json!({
            "stage": args.file,
            "up_axis": t.up_axis,
            "meters_per_unit": t.meters_per_unit,
            "time_range": t.time_range,
            "time": t.time,
            "entries": entries,
            "not_rendered": t.warnings,
            "document": t.text,
        });
        println!("{}", serde_json::to_string_pretty(&doc).expect("JSON values serialise"));
        return ExitCode::SUCCESS;
    }
    let mut out = format!(
        "{}: USD stage, upAxis {}, metersPerUnit {}\n",
        args.file.display(),
        t.up_axis,
        t.meters_per_unit
    );
    match (t.time_range, t.time) {
        (Some((a, b)), Some(now)) => out += &format!("  frames {a} to {b}, read at {now}\n"),
        (None, Some(now)) => out += &format!("  read at time {now}\n"),
        (_, None) => out += "  no time samples read (default values)\n",
    }
    let doc: toml::Table = toml::from_str(&t.text).unwrap_or_default();
    for o in &t.origins {
        let kind = doc
            .get(o.array)
            .and_then(|a| a.as_array())
            .and_then(|a| a.get(o.index))
            .and_then(|e| e.get("type").or_else(|| e.get("shader")).or_else(|| e.get("group")))
            .and_then(|v| v.as_str())
            .unwrap_or("");
        out += &format!("  {}.{:<3} {:<12} {}\n", o.array, o.index, kind, o.prim);
    }
    for w in &t.warnings {
        out += &format!("  not rendered: {w}\n");
    }
    print!("{out}");
    ExitCode::SUCCESS
}
