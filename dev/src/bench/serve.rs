//! `nimbus-dev bench serve`: from saving a shader file to the first refreshed
//! image of `nimbus serve`, on a temporary copy of a library example.
//!
//! The example is copied to a temporary folder with its first layer's
//! library shader (or its `shader`) written beside it as a `.osl` file,
//! which each edit rewrites with one more comment line (the file changes,
//! so its volume is rebuilt and re-rendered; the image itself stays the
//! same, which does not change the work). The server runs in this
//! process; the time is from the write to the moment the new image is
//! published (encoded, what `GET /api/image.png` returns), polled every
//! 0.5 ms. The server's own figure, from the first file event, is printed
//! beside it.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use nimbus::serve;

/// A temporary copy of `scene` whose first shader is a local file; returns
/// (scene path, shader path, folder).
pub fn prepare(scene: &Path) -> Result<(PathBuf, PathBuf, PathBuf), String> {
    let src_dir = scene.parent().unwrap_or(Path::new("."));
    let dir = std::env::temp_dir().join(format!("nimbus-bench-serve-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let text = std::fs::read_to_string(scene).map_err(|e| format!("{}: {e}", scene.display()))?;
    let doc: toml::Table = toml::from_str(&text).map_err(|e| e.to_string())?;
    let vol = doc
        .get("volumes")
        .and_then(|v| v.as_array())
        .and_then(|a| a.first())
        .ok_or("the scene has no [[volumes]]")?;
    if let Some(f) = vol.get("file").and_then(|f| f.as_str()) {
        let to = dir.join(f);
        std::fs::create_dir_all(to.parent().unwrap_or(&dir)).map_err(|e| e.to_string())?;
        std::fs::copy(src_dir.join(f), &to).map_err(|e| format!("{f}: {e}"))?;
    }
    let (shader_name, text) = if let Some(g) = vol.get("group").and_then(|g| g.as_str()) {
        let gtext = std::fs::read_to_string(src_dir.join(g)).map_err(|e| format!("{g}: {e}"))?;
        let name = gtext
            .lines()
            .find_map(|l| l.trim().strip_prefix("shader ").and_then(|r| r.split_whitespace().next()))
            .ok_or("the group has no layer")?
            .to_string();
        let gtext = gtext.replacen(&format!("shader {name} "), &format!("shader {name}.osl "), 1);
        std::fs::write(dir.join(g), gtext).map_err(|e| e.to_string())?;
        (name, text)
    } else {
        let name = vol.get("shader").and_then(|s| s.as_str()).ok_or("no shader")?.to_string();
        let text = text.replacen(&format!("\"{name}\""), &format!("\"{name}.osl\""), 1);
        (name, text)
    };
    let src = nimbus_shaders::source(&format!("{shader_name}.osl"))
        .ok_or_else(|| format!("`{shader_name}` is not a library shader"))?;
    let shader = dir.join(format!("{shader_name}.osl"));
    std::fs::write(&shader, src).map_err(|e| e.to_string())?;
    let scene_copy = dir.join(scene.file_name().unwrap_or_default());
    std::fs::write(&scene_copy, text).map_err(|e| e.to_string())?;
    Ok((scene_copy, shader, dir))
}

fn wait_for(running: &serve::Running, what: impl Fn(&serve::State) -> bool) -> Result<(), String> {
    let t0 = Instant::now();
    loop {
        {
            let st = running.shared.state();
            if what(&st) {
                return Ok(());
            }
            if let Some(e) = &st.error {
                return Err(e.clone());
            }
        }
        if t0.elapsed() > Duration::from_secs(120) {
            return Err("no image after 120 s".into());
        }
        std::thread::sleep(Duration::from_micros(500));
    }
}

pub fn run(json: bool, scene: &Path, edits: usize) -> ExitCode {
    match measure(scene, edits.max(1)) {
        Ok((times, server, compile)) => {
            let mut sorted = times.clone();
            sorted.sort_by(f64::total_cmp);
            let median = sorted[sorted.len() / 2];
            let max = sorted[sorted.len() - 1];
            if json {
                println!(
                    "{}",
                    serde_json::json!({
                        "scene": scene.display().to_string(), "edits": times.len(),
                        "save_to_image_ms": times, "median_ms": median, "max_ms": max,
                        "server_first_image_ms": server, "compile_ms": compile,
                    })
                );
            } else {
                println!("nimbus serve on {}: {} saves of a shader file", scene.display(), times.len());
                println!("| | median | min | max |");
                println!("|---|---|---|---|");
                let row = |name: &str, v: &[f64]| {
                    let mut s = v.to_vec();
                    s.sort_by(f64::total_cmp);
                    println!("| {name} | {:.1} | {:.1} | {:.1} |", s[s.len() / 2], s[0], s[s.len() - 1]);
                };
                row("save to first image, ms", &times);
                row("first file event to first image, ms (server)", &server);
                row("rebuild (compile, link, JIT), ms", &compile);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

type Times = (Vec<f64>, Vec<f64>, Vec<f64>);

fn measure(scene: &Path, edits: usize) -> Result<Times, String> {
    let (scene, shader, dir) = prepare(scene)?;
    let running = serve::start(scene, "127.0.0.1:0".parse().expect("an address"), 0)?;
    let out: Result<Times, String> = (|| {
        wait_for(&running, |st| st.generation > 0 && !st.busy)?;
        let original = std::fs::read_to_string(&shader).map_err(|e| e.to_string())?;
        let (mut times, mut server, mut compile) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..edits {
            let (gen0, rev0) = {
                let st = running.shared.state();
                (st.generation, st.revision)
            };
            // A comment changes the file, not the image: the rebuild and
            // the first pass are what is timed.
            let text = format!("{original}\n// edit {k}\n");
            let t0 = Instant::now();
            std::fs::write(&shader, text).map_err(|e| e.to_string())?;
            wait_for(&running, |st| st.generation > gen0 && st.image_revision > rev0)?;
            times.push(t0.elapsed().as_secs_f64() * 1e3);
            {
                let st = running.shared.state();
                server.push(st.first_image_ms.unwrap_or(f64::NAN));
                compile.push(st.compile_ms);
            }
            // Let the preview finish, as a person looks before saving again.
            wait_for(&running, |st| !st.busy || st.stage == "final")?;
            std::thread::sleep(Duration::from_millis(50));
        }
        Ok((times, server, compile))
    })();
    running.stop();
    let _ = std::fs::remove_dir_all(dir);
    out
}
