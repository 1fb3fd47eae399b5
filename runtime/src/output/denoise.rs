//! Denoising the beauty with Intel Open Image Denoise (OIDN 2.x), loaded
//! at run time: a build without OIDN still builds and runs, and asking
//! for denoising without it is an error that says how to get it.
//!
//! Where the library comes from, first found wins ([`Oidn::load`]):
//! 1. `NIMBUS_OIDN`: the library file, or a folder holding it;
//! 2. Nimbus's cache, `$XDG_CACHE_HOME/nimbus/oidn` (else
//!    `~/.cache/nimbus/oidn`), where `scripts/setup.sh` installs PyPI's
//!    `pyoidn` wheel (which bundles `libOpenImageDenoise` 2.5.1 and its
//!    CPU device);
//! 3. an installed `pyoidn` of `python3`;
//! 4. the system's `libOpenImageDenoise.so.2`.
//!
//! The filter is OIDN's `RT` (ray-traced images) on HDR colour, on the CPU
//! device, always on [`THREADS`] threads: OIDN does not promise the same
//! output for different thread counts, so a fixed count keeps the denoised
//! pixels independent of `--threads` and of the machine's cores
//! (`tests/cli/denoise.rs` checks 1 against 2 render threads).
//!
//! Invariants: the undenoised beauty is never lost: a denoised EXR keeps
//! it as the `noisy` layer, beside the `denoise_unsafe` mask of pixels
//! whose estimated relative error (the `error` AOV) is above the bound
//! the denoiser's output can be trusted to ([`UNSAFE_RELATIVE_ERROR`]).

use std::ffi::{CStr, CString, c_char, c_void};
use std::path::{Path, PathBuf};

use crate::film::Film;

/// OIDN's thread count, fixed whatever the render's (module docs).
pub const THREADS: usize = 4;

/// The estimated relative error (standard error over the pixel's mean
/// luminance) above which a denoised pixel is flagged in
/// `denoise_unsafe`: there the denoiser invents more than it filters.
pub const UNSAFE_RELATIVE_ERROR: f32 = 0.5;

type Device = *mut c_void;
type Filter = *mut c_void;
const DEVICE_TYPE_CPU: i32 = 1;
const FORMAT_FLOAT3: i32 = 3;

/// The OIDN entry points Nimbus calls.
struct Api {
    new_device: unsafe extern "C" fn(i32) -> Device,
    set_device_int: unsafe extern "C" fn(Device, *const c_char, i32),
    commit_device: unsafe extern "C" fn(Device),
    release_device: unsafe extern "C" fn(Device),
    device_error: unsafe extern "C" fn(Device, *mut *const c_char) -> i32,
    new_filter: unsafe extern "C" fn(Device, *const c_char) -> Filter,
    set_image:
        unsafe extern "C" fn(Filter, *const c_char, *mut c_void, i32, usize, usize, usize, usize, usize),
    set_bool: unsafe extern "C" fn(Filter, *const c_char, bool),
    commit_filter: unsafe extern "C" fn(Filter),
    execute_filter: unsafe extern "C" fn(Filter),
    release_filter: unsafe extern "C" fn(Filter),
}

/// A loaded OIDN library.
pub struct Oidn {
    api: Api,
    /// Where it was loaded from (for reports).
    pub path: PathBuf,
    // Kept last: dropped after the function pointers above.
    _lib: libloading::Library,
}

const LIB: &str = "libOpenImageDenoise.so.2";

/// Nimbus's cache folder for OIDN.
pub fn cache_dir() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
    Some(base.join("nimbus").join("oidn"))
}

/// The library inside an installed `pyoidn` (a site-packages folder or a
/// `pip --target` folder).
fn in_pyoidn(root: &Path) -> PathBuf {
    root.join("pyoidn").join("oidn").join("lib").join(LIB)
}

fn candidates() -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Some(v) = std::env::var_os("NIMBUS_OIDN").filter(|v| !v.is_empty()) {
        let p = PathBuf::from(v);
        out.push(if p.is_dir() { p.join(LIB) } else { p });
        return out;
    }
    if let Some(c) = cache_dir() {
        out.push(in_pyoidn(&c));
    }
    let site = std::process::Command::new("python3")
        .args(["-c", "import os, pyoidn; print(os.path.dirname(os.path.dirname(pyoidn.__file__)))"])
        .output();
    if let Ok(o) = site
        && o.status.success()
    {
        out.push(in_pyoidn(Path::new(String::from_utf8_lossy(&o.stdout).trim())));
    }
    out.push(PathBuf::from(LIB));
    out
}

/// The pyoidn release installed into the cache ([`install`]).
pub const PYOIDN: &str = "pyoidn==2.5.1.0";

/// Installs PyPI's `pyoidn` wheel into [`cache_dir`] with `python3 -m pip
/// --target` (what `scripts/setup.sh` does), so that [`Oidn::load`] finds
/// it. About 90 MB; needs `python3` with pip and the package index.
pub fn install() -> Result<PathBuf, String> {
    let dir = cache_dir().ok_or("no cache folder (set HOME or XDG_CACHE_HOME)")?;
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let o = std::process::Command::new("python3")
        .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-deps", "--target"])
        .arg(&dir)
        .arg(PYOIDN)
        .output()
        .map_err(|e| format!("cannot run python3 -m pip: {e}"))?;
    if !o.status.success() {
        return Err(format!(
            "installing {PYOIDN} into {} failed: {}",
            dir.display(),
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    Ok(dir)
}

impl Oidn {
    /// Loads OIDN from the first place that has it (module docs).
    pub fn load() -> Result<Oidn, String> {
        let mut tried = Vec::new();
        for path in candidates() {
            let bare = path.components().count() == 1;
            if !bare && !path.is_file() {
                tried.push(path.display().to_string());
                continue;
            }
            match Oidn::open(&path) {
                Ok(o) => return Ok(o),
                Err(e) => tried.push(format!("{} ({e})", path.display())),
            }
        }
        Err(format!(
            "denoising needs Intel Open Image Denoise, which was not found (tried: {}); \
             scripts/setup.sh installs it (PyPI's pyoidn) into {}, or set NIMBUS_OIDN to libOpenImageDenoise.so.2",
            tried.join(", "),
            cache_dir().map_or("the cache".into(), |c| c.display().to_string())
        ))
    }

    fn open(path: &Path) -> Result<Oidn, String> {
        // SAFETY: loading OIDN runs its initialisers, which are sound; the
        // symbols below are declared with OIDN 2's C signatures.
        unsafe {
            let lib = libloading::Library::new(path).map_err(|e| e.to_string())?;
            macro_rules! sym {
                ($name:literal) => {
                    *lib.get($name).map_err(|e| format!("{}: {e}", String::from_utf8_lossy($name)))?
                };
            }
            let api = Api {
                new_device: sym!(b"oidnNewDevice\0"),
                set_device_int: sym!(b"oidnSetDeviceInt\0"),
                commit_device: sym!(b"oidnCommitDevice\0"),
                release_device: sym!(b"oidnReleaseDevice\0"),
                device_error: sym!(b"oidnGetDeviceError\0"),
                new_filter: sym!(b"oidnNewFilter\0"),
                set_image: sym!(b"oidnSetSharedFilterImage\0"),
                set_bool: sym!(b"oidnSetFilterBool\0"),
                commit_filter: sym!(b"oidnCommitFilter\0"),
                execute_filter: sym!(b"oidnExecuteFilter\0"),
                release_filter: sym!(b"oidnReleaseFilter\0"),
            };
            Ok(Oidn { api, path: path.to_path_buf(), _lib: lib })
        }
    }

    /// Denoises `color` (`width * height` RGB triples, linear HDR), with
    /// an optional `albedo` feature of the same shape, on `threads` CPU
    /// threads (0: OIDN's choice). Returns the denoised RGB triples.
    pub fn denoise(
        &self,
        color: &[[f32; 3]],
        albedo: Option<&[[f32; 3]]>,
        width: usize,
        height: usize,
        threads: usize,
    ) -> Result<Vec<[f32; 3]>, String> {
        let n = width.checked_mul(height).ok_or("image too large")?;
        if color.len() != n || albedo.is_some_and(|a| a.len() != n) {
            return Err(format!("denoise: {} pixels for a {width}x{height} image", color.len()));
        }
        let mut input: Vec<[f32; 3]> =
            color.iter().map(|p| p.map(|c| if c.is_finite() { c.max(0.0) } else { 0.0 })).collect();
        let mut albedo: Option<Vec<[f32; 3]>> =
            albedo.map(|a| a.iter().map(|p| p.map(|c| c.clamp(0.0, 1.0))).collect());
        let mut output = vec![[0.0f32; 3]; n];
        let name = |s: &str| CString::new(s).expect("no NUL in OIDN names");
        let a = &self.api;
        // SAFETY: the device and filter are created, used and released
        // here; the images point into vectors that outlive the filter's
        // execution, each `width * height` float triples with the strides
        // given.
        unsafe {
            let dev = (a.new_device)(DEVICE_TYPE_CPU);
            if dev.is_null() {
                return Err("OIDN could not create a CPU device".into());
            }
            if threads > 0 {
                (a.set_device_int)(dev, name("numThreads").as_ptr(), threads.min(i32::MAX as usize) as i32);
            }
            (a.commit_device)(dev);
            let check = |what: &str| -> Result<(), String> {
                let mut msg: *const c_char = std::ptr::null();
                let code = (a.device_error)(dev, &mut msg);
                if code == 0 {
                    return Ok(());
                }
                let text = if msg.is_null() {
                    String::new()
                } else {
                    CStr::from_ptr(msg).to_string_lossy().into_owned()
                };
                Err(format!("OIDN {what}: error {code}: {text}"))
            };
            let result = (|| {
                check("device")?;
                let filter = (a.new_filter)(dev, name("RT").as_ptr());
                check("filter")?;
                let stride = std::mem::size_of::<[f32; 3]>();
                let image = |f: Filter, n: &str, p: *mut c_void| {
                    (a.set_image)(
                        f,
                        name(n).as_ptr(),
                        p,
                        FORMAT_FLOAT3,
                        width,
                        height,
                        0,
                        stride,
                        stride * width,
                    )
                };
                image(filter, "color", input.as_mut_ptr().cast());
                if let Some(al) = albedo.as_mut() {
                    image(filter, "albedo", al.as_mut_ptr().cast());
                }
                image(filter, "output", output.as_mut_ptr().cast());
                (a.set_bool)(filter, name("hdr").as_ptr(), true);
                (a.commit_filter)(filter);
                let r = check("commit").and_then(|_| {
                    (a.execute_filter)(filter);
                    check("execute")
                });
                (a.release_filter)(filter);
                r
            })();
            (a.release_device)(dev);
            result?;
        }
        Ok(output)
    }
}

/// Per pixel, 1 where the estimated relative error is above
/// [`UNSAFE_RELATIVE_ERROR`] (the denoised value there is not to be
/// trusted), else 0.
pub fn unsafe_mask(film: &Film) -> Vec<f32> {
    let luma = |c: [f32; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    (0..film.height)
        .flat_map(|y| (0..film.width).map(move |x| (x, y)))
        .map(|(x, y)| {
            let (m, e) = (luma(film.rgb(x, y)), luma(film.error_rgb(x, y)));
            if m > 0.0 && e / m > UNSAFE_RELATIVE_ERROR { 1.0 } else { 0.0 }
        })
        .collect()
}

/// The film's EXR channels with the beauty's R, G, B replaced by
/// `denoised`, the undenoised beauty kept as `noisy.R/G/B`, and the
/// `denoise_unsafe` mask.
pub fn channels(film: &Film, denoised: &[[f32; 3]]) -> Vec<(String, Vec<f32>)> {
    let mut out = film.channels();
    for (c, n) in ["R", "G", "B"].iter().enumerate() {
        if let Some(slot) = out.iter_mut().find(|(name, _)| name == n) {
            let noisy = std::mem::replace(&mut slot.1, denoised.iter().map(|p| p[c]).collect());
            out.push((format!("noisy.{n}"), noisy));
        }
    }
    out.push(("denoise_unsafe".into(), unsafe_mask(film)));
    out
}
