//! The scene being served: its text, the parameter values set from the
//! page, the files it depends on, and the two built scenes (preview and
//! final) with their volumes kept between edits.
//!
//! What a change rebuilds:
//! - the scene file: everything (any key may have changed);
//! - a shader, group, include or volume file: only the `[[volumes]]` whose
//!   dependencies contain it, each built alone through the scene loader
//!   from a one-volume copy of the scene (same camera and resolution, so
//!   the same field levels), then put back in its slot; the other volumes
//!   keep their compiled code, majorants and loaded fields;
//! - a parameter from the page: only its volume (its instance values are
//!   folded into its compiled code, so that volume is specialized again).
//!
//! A one-volume build that fails is re-run as a build of the whole file
//! so the error names the scene's own lines.
//!
//! Every build goes through the library's loader ([`crate::render::load`],
//! with `nimbus render --preview`'s options for the preview stage) and
//! [`crate::render::with_media`]; of its siblings this imports `params`
//! only (the page's values and controls).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Instant;

use nimbus_runtime::build::Scene;
use nimbus_runtime::media::Medium;

use super::params::{self, Control, Setting};
use crate::render::{Options, SceneSource, load, with_media};

/// One of the two renders of an edit.
pub struct Stage {
    pub name: &'static str,
    /// The loader's options: `preview` as `nimbus render --preview`, or
    /// none (the scene's own settings).
    opts: Options,
    pub scene: Option<Scene>,
}

/// The scene text `text`, read as the file `path`, loaded with `opts`.
fn parse(path: &Path, text: &str, opts: &Options) -> Result<Scene, nimbus_runtime::scene_file::SceneError> {
    load(SceneSource::Text { name: path, text }, opts)
}

/// What changed since the last build.
#[derive(Clone, Debug, Default)]
pub struct Change {
    pub files: BTreeSet<PathBuf>,
    /// Volumes whose page-set parameters changed.
    pub volumes: BTreeSet<usize>,
    /// Values posted from the page.
    pub values: Vec<Setting>,
}

impl Change {
    pub fn merge(&mut self, o: Change) {
        self.files.extend(o.files);
        self.volumes.extend(o.volumes);
        self.values.extend(o.values);
    }
}

pub struct Session {
    pub path: PathBuf,
    dir: PathBuf,
    /// The scene file's text as last read, and its table.
    text: String,
    doc: toml::Table,
    /// The last read of the scene file failed: read it again next time.
    stale: bool,
    /// Parameter values set from the page: (volume, key) -> value.
    pub set: BTreeMap<(usize, String), toml::Value>,
    pub stages: [Stage; 2],
    /// Per stage, what is to be rebuilt before it renders again (a stage
    /// a new change cancels keeps its share for the next build).
    dirty: [Dirty; 2],
    /// Per volume, the files it reads (shaders, groups, includes, volume
    /// files); `global` are the scene file and the other files it names.
    vol_deps: Vec<BTreeSet<PathBuf>>,
    global_deps: BTreeSet<PathBuf>,
    pub controls: Vec<Control>,
}

#[derive(Clone, Debug, Default)]
struct Dirty {
    full: bool,
    vols: BTreeSet<usize>,
}

/// What a stage's build did.
pub struct Built {
    pub compile_ms: f64,
    /// Volumes rebuilt (`None`: the whole scene).
    pub rebuilt: Option<Vec<usize>>,
}

impl Session {
    pub fn new(path: &Path) -> Session {
        let path = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let preview = Options { preview: true, ..Options::default() };
        let full = Dirty { full: true, vols: BTreeSet::new() };
        Session {
            path,
            dir,
            text: String::new(),
            doc: toml::Table::new(),
            stale: true,
            set: BTreeMap::new(),
            stages: [
                Stage { name: "preview", opts: preview, scene: None },
                Stage { name: "final", opts: Options::default(), scene: None },
            ],
            dirty: [full.clone(), full],
            vol_deps: Vec::new(),
            global_deps: BTreeSet::new(),
            controls: Vec::new(),
        }
    }

    /// Every file a change of which matters.
    pub fn watched(&self) -> BTreeSet<PathBuf> {
        let mut all = self.global_deps.clone();
        all.insert(canonical(&self.path));
        for d in &self.vol_deps {
            all.extend(d.iter().cloned());
        }
        all
    }

    /// Takes a change: the page's values, the scene file re-read if it
    /// changed, and what each stage must rebuild. Cheap (no compiling).
    pub fn take_change(&mut self, change: &Change) -> Result<(), String> {
        let mut vols = change.volumes.clone();
        for v in &change.values {
            vols.insert(v.volume);
            self.set.insert((v.volume, v.key.clone()), v.value.clone());
        }
        for (i, deps) in self.vol_deps.iter().enumerate() {
            if change.files.iter().any(|f| deps.contains(f)) {
                vols.insert(i);
            }
        }
        let scene_file = canonical(&self.path);
        let full = self.stale
            || change.files.contains(&scene_file)
            || change.files.iter().any(|f| self.global_deps.contains(f));
        for d in &mut self.dirty {
            d.full |= full;
            d.vols.extend(vols.iter().copied());
        }
        if full {
            self.stale = true;
            let text = std::fs::read_to_string(&self.path)
                .map_err(|e| format!("{}: cannot read scene file: {e}", self.path.display()))?;
            let doc: toml::Table = toml::from_str(&text).map_err(|_| {
                // The loader names the line and key.
                match parse(&self.path, &text, &Options::default()) {
                    Err(e) => e.to_string(),
                    Ok(_) => format!("{}: not a TOML table", self.path.display()),
                }
            })?;
            self.text = text;
            self.doc = doc;
            self.stale = false;
        }
        let nvol = self.doc.get("volumes").and_then(|v| v.as_array()).map_or(0, |a| a.len());
        // Page values for volumes that no longer exist are dropped.
        self.set.retain(|(i, _), _| *i < nvol);
        Ok(())
    }

    /// Rebuilds what stage `k` needs; on error its previous scene stays.
    pub fn build_stage(&mut self, k: usize) -> Result<Built, String> {
        let t0 = Instant::now();
        let (text, doc) = (&self.text, &self.doc);
        let nvol = doc.get("volumes").and_then(|v| v.as_array()).map_or(0, |a| a.len());
        let d = &self.dirty[k];
        let st = &self.stages[k];
        let whole = d.full
            || doc.get("render").and_then(|r| r.get("march_step_voxels")).is_some()
            || st.scene.as_ref().is_none_or(|s| s.media.len() != nvol);
        let (scene, rebuilt) = if whole {
            (self.build_full(text, doc, &st.opts)?, None)
        } else {
            let prev = st.scene.as_ref().expect("checked above");
            let vols: Vec<usize> = d.vols.iter().copied().filter(|&i| i < nvol).collect();
            let mut media = prev.media.clone();
            for &i in &vols {
                media[i] = self.build_volume(text, doc, i, &st.opts)?;
            }
            let scene = if vols.is_empty() { prev.clone() } else { with_media(prev, media) };
            (scene, Some(vols))
        };
        self.stages[k].scene = Some(scene);
        self.dirty[k] = Dirty::default();
        Ok(Built { compile_ms: t0.elapsed().as_secs_f64() * 1e3, rebuilt })
    }

    /// The files to watch and the page's controls, from the current text
    /// (after the first image: it compiles every shader's front end).
    pub fn refresh(&mut self) {
        let doc = self.doc.clone();
        self.refresh_deps(&doc);
        self.controls = params::controls(&self.dir, &doc, &self.set);
    }

    /// The scene text with the page's values applied (the file's own text,
    /// with its line numbers, when there are none).
    fn build_full(&self, text: &str, doc: &toml::Table, opts: &Options) -> Result<Scene, String> {
        if self.set.is_empty() {
            return parse(&self.path, text, opts).map_err(|e| e.to_string());
        }
        let mut doc = doc.clone();
        self.apply_set(&mut doc, None);
        let t = toml::to_string(&doc).map_err(|e| e.to_string())?;
        parse(&self.path, &t, opts).map_err(|e| {
            // Name the file's own lines if the file itself is at fault.
            parse(&self.path, text, opts).err().unwrap_or(e).to_string()
        })
    }

    /// Volume `i` built alone: the scene with only that volume.
    fn build_volume(
        &self,
        text: &str,
        doc: &toml::Table,
        i: usize,
        opts: &Options,
    ) -> Result<Medium, String> {
        let mut one = doc.clone();
        self.apply_set(&mut one, Some(i));
        if let Some(toml::Value::Array(v)) = one.get_mut("volumes") {
            let keep = v[i].clone();
            *v = vec![keep];
        }
        let t = toml::to_string(&one).map_err(|e| e.to_string())?;
        match parse(&self.path, &t, opts) {
            Ok(mut s) if s.media.len() == 1 => Ok(s.media.remove(0)),
            Ok(_) => Err(format!("{}: volume {} did not build", self.path.display(), i + 1)),
            Err(e) => Err(self.build_full(text, doc, opts).err().unwrap_or_else(|| e.to_string())),
        }
    }

    /// Writes the page's values into `doc`'s `volumes[*].params` (only
    /// volume `only`, if given).
    fn apply_set(&self, doc: &mut toml::Table, only: Option<usize>) {
        let Some(toml::Value::Array(vols)) = doc.get_mut("volumes") else { return };
        for ((i, key), v) in &self.set {
            if only.is_some_and(|o| o != *i) {
                continue;
            }
            let Some(toml::Value::Table(t)) = vols.get_mut(*i) else { continue };
            let p = t.entry("params").or_insert_with(|| toml::Value::Table(toml::Table::new()));
            if let toml::Value::Table(p) = p {
                p.insert(key.clone(), v.clone());
            }
        }
    }

    fn refresh_deps(&mut self, doc: &toml::Table) {
        let vols = doc.get("volumes").and_then(|v| v.as_array()).cloned().unwrap_or_default();
        self.vol_deps = vols.iter().map(|v| volume_deps(&self.dir, v)).collect();
        // Meshes, sky textures: any other string naming a file.
        let mut global = BTreeSet::new();
        for (k, v) in doc {
            if k != "volumes" {
                files_named(&self.dir, v, &mut global);
            }
        }
        self.global_deps = global;
    }
}

pub fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

fn files_named(dir: &Path, v: &toml::Value, out: &mut BTreeSet<PathBuf>) {
    match v {
        toml::Value::String(s) => {
            let p = dir.join(s);
            if !s.is_empty() && p.is_file() {
                out.insert(canonical(&p));
            }
        }
        toml::Value::Array(a) => a.iter().for_each(|x| files_named(dir, x, out)),
        toml::Value::Table(t) => t.values().for_each(|x| files_named(dir, x, out)),
        _ => {}
    }
}

/// The files a `[[volumes]]` table reads: its shader and the files that
/// includes, or its group and the shader files of its layers, and its
/// volume file.
fn volume_deps(dir: &Path, v: &toml::Value) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let s = |k: &str| v.get(k).and_then(|x| x.as_str());
    if let Some(sh) = s("shader")
        && !nimbus_runtime::media::volume::compile::is_library_name(sh)
    {
        shader_deps(&dir.join(sh), &mut out);
    }
    if let Some(g) = s("group") {
        let path = dir.join(g);
        out.insert(canonical(&path));
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        if let Some(grp) = params::read_group(&path) {
            for l in &grp.layers {
                if l.shader.contains('/') || l.shader.contains('\\') || l.shader.ends_with(".osl") {
                    shader_deps(&base.join(&l.shader), &mut out);
                }
            }
        }
    }
    if let Some(f) = s("file") {
        out.insert(canonical(&dir.join(f)));
    }
    out
}

/// A shader file and every file its preprocessor reads.
fn shader_deps(path: &Path, out: &mut BTreeSet<PathBuf>) {
    out.insert(canonical(path));
    let mut sm = nimbus_lang::span::SourceMap::new();
    let _ = nimbus_lang::parser::parse_file(
        &mut sm,
        path,
        &nimbus_runtime::media::volume::compile::front_end_options(),
    );
    for f in &sm.files {
        let p = Path::new(&f.name);
        if p.is_file() {
            out.insert(canonical(p));
        }
    }
}
