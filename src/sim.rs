//! Running a solver preset (`nimbus_sim`) and writing its frames: one file
//! per frame, named by a path with a frame token (`fire.$F4.vdb`,
//! `fire.####.f3d`), each written atomically, so a stopped run never leaves
//! a half-written frame.
//!
//! A simulation is sequential: frame N needs frames 1..N-1, so a run
//! simulates from frame 1 and writes the frames of the asked range.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nimbus_runtime::field::Field;
use nimbus_runtime::scene_file::frames;
use nimbus_sim::{Sim, StepStats, presets::Preset};

use crate::volume::{write_f3d, write_vdb};

/// A cache file format, chosen by the output path's extension.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Format {
    Vdb,
    F3d,
}

impl Format {
    pub fn of(path: &str) -> Result<Format, String> {
        match Path::new(path).extension().and_then(|e| e.to_str()) {
            Some("vdb") => Ok(Format::Vdb),
            Some("f3d") => Ok(Format::F3d),
            _ => Err(format!("`{path}`: the output must end in .vdb or .f3d")),
        }
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct SimOptions {
    pub preset: Preset,
    /// Cells across x (None: the preset's).
    pub res: Option<usize>,
    /// Frames to write, `first..=last` (1-based; None: 1..=the preset's
    /// count). The preset's preroll frames (0, -1, ...) run first, unwritten.
    pub frames: Option<(i64, i64)>,
    /// Output path with a frame token.
    pub output: String,
    /// Scalars below this are written as 0 (`nimbus_sim::output::CUTOFF`
    /// by default).
    pub cutoff: f32,
}

/// One written frame.
#[derive(Clone, Debug)]
pub struct FrameReport {
    pub frame: i64,
    pub last: i64,
    /// Seconds simulating the frame (its steps).
    pub seconds: f64,
    pub steps: Vec<StepStats>,
    /// Where it was written (None: simulated to reach the range, not written).
    pub path: Option<PathBuf>,
    pub bytes: usize,
}

/// Runs the simulation, calling `on_frame` after each frame; stops at the
/// first error (a frame that cannot be written), naming the file.
pub fn run(opts: &SimOptions, mut on_frame: impl FnMut(&FrameReport)) -> Result<Sim, String> {
    let format = Format::of(&opts.output)?;
    if !frames::has_frame_tokens(&opts.output) {
        return Err(format!(
            "`{}` has no frame token ($F4 or ####): every frame would overwrite the last",
            opts.output
        ));
    }
    let (first, last) = opts.frames.unwrap_or((1, i64::from(opts.preset.frames)));
    if first < 1 || last < first || last > 100_000 {
        return Err(format!("frames {first}-{last}: a range within 1..=100000 is expected"));
    }
    let mut sim = Sim::new(opts.preset.clone(), opts.res)?;
    let preroll = i64::from(opts.preset.preroll);
    for frame in 1 - preroll..=last {
        let t0 = Instant::now();
        let steps = sim.frame();
        let seconds = t0.elapsed().as_secs_f64();
        let mut report = FrameReport { frame, last, seconds, steps, path: None, bytes: 0 };
        if frame >= first {
            let path = PathBuf::from(frames::resolve(&opts.output, Some(frame))?);
            let fields = nimbus_sim::output::frame_fields(&sim, frame, opts.cutoff)?;
            let refs: Vec<&Field> = fields.iter().collect();
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
            }
            report.bytes = match format {
                Format::F3d => write_f3d(&path, &refs)?,
                Format::Vdb => write_vdb(&path, &refs)?,
            };
            report.path = Some(path);
        }
        on_frame(&report);
    }
    Ok(sim)
}
