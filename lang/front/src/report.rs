//! Rendering of [`Diagnostic`]s as text (codespan-reporting 0.13).
//!
//! [`render`] prints each diagnostic as
//!
//! ```text
//! error: expected `;`, found `}`
//!   ┌─ shader.osl:3:10
//!   │
//! 3 │     x = 1
//!   │          ^ expected `;` here
//!   │
//!   = help: ...
//! ```
//!
//! A diagnostic whose spans are all dummy (e.g. "cannot read `x.osl`") is
//! printed as its message and notes only. Rendering never fails: a label
//! whose span does not lie inside one file is dropped.

use codespan_reporting::diagnostic::{Diagnostic as CsDiagnostic, Label as CsLabel, Severity as CsSeverity};
use codespan_reporting::files::{Error as FilesError, Files};
use codespan_reporting::term::{self, Config};

use crate::diagnostics::{Diagnostic, Severity};
use crate::span::{FileId, SourceMap};

impl<'a> Files<'a> for SourceMap {
    type FileId = FileId;
    type Name = &'a str;
    type Source = &'a str;

    fn name(&'a self, id: FileId) -> Result<&'a str, FilesError> {
        self.files.get(id.0 as usize).map(|f| f.name.as_str()).ok_or(FilesError::FileMissing)
    }

    fn source(&'a self, id: FileId) -> Result<&'a str, FilesError> {
        self.files.get(id.0 as usize).map(|f| f.text.as_str()).ok_or(FilesError::FileMissing)
    }

    fn line_index(&'a self, id: FileId, byte_index: usize) -> Result<usize, FilesError> {
        let f = self.files.get(id.0 as usize).ok_or(FilesError::FileMissing)?;
        Ok(f.line_starts.partition_point(|&s| s as usize <= byte_index).saturating_sub(1))
    }

    fn line_range(&'a self, id: FileId, line_index: usize) -> Result<std::ops::Range<usize>, FilesError> {
        let f = self.files.get(id.0 as usize).ok_or(FilesError::FileMissing)?;
        let n = f.line_starts.len();
        if line_index > n {
            return Err(FilesError::LineTooLarge { given: line_index, max: n });
        }
        let start = f.line_starts.get(line_index).map_or(f.text.len(), |&s| s as usize);
        let end = f.line_starts.get(line_index + 1).map_or(f.text.len(), |&s| s as usize);
        Ok(start..end)
    }
}

/// Converts one diagnostic to codespan's form (file-local byte ranges).
fn convert(d: &Diagnostic, sm: &SourceMap) -> CsDiagnostic<FileId> {
    let severity = match d.severity {
        Severity::Error => CsSeverity::Error,
        Severity::Warning => CsSeverity::Warning,
    };
    let mut labels = Vec::new();
    for l in &d.labels {
        if l.span.is_dummy() {
            continue;
        }
        let Some(id) = sm.file_of(l.span.lo) else { continue };
        let f = sm.file(id);
        if l.span.hi < l.span.lo || (l.span.hi - f.base) as usize > f.text.len() {
            continue;
        }
        let mut lo = (l.span.lo - f.base) as usize;
        let mut hi = (l.span.hi - f.base) as usize;
        // Keep ranges on character boundaries.
        while lo > 0 && !f.text.is_char_boundary(lo) {
            lo -= 1;
        }
        while hi < f.text.len() && !f.text.is_char_boundary(hi) {
            hi += 1;
        }
        let label = if l.primary { CsLabel::primary(id, lo..hi) } else { CsLabel::secondary(id, lo..hi) };
        labels.push(label.with_message(l.message.clone()));
    }
    // Primary labels first so the header location names the primary span.
    labels.sort_by_key(|l| l.style != codespan_reporting::diagnostic::LabelStyle::Primary);
    CsDiagnostic::new(severity)
        .with_message(d.message.clone())
        .with_labels(labels)
        .with_notes(d.notes.clone())
}

/// Renders diagnostics as text, optionally with ANSI colours.
pub fn render(diags: &[Diagnostic], sm: &SourceMap, color: bool) -> String {
    let config = Config::default();
    let mut out = String::new();
    for d in diags {
        let cs = convert(d, sm);
        if color {
            let mut w = term::termcolor::Ansi::new(Vec::new());
            if term::emit_to_write_style(&mut w, &config, sm, &cs).is_ok() {
                out.push_str(&String::from_utf8_lossy(&w.into_inner()));
                continue;
            }
        } else {
            let mut s = String::new();
            if term::emit_to_string(&mut s, &config, sm, &cs).is_ok() {
                out.push_str(&s);
                continue;
            }
        }
        // Fallback: the message alone (only if a file vanished).
        out.push_str(&format!("{}: {}\n", d.severity_name(), d.message));
    }
    out
}

trait SeverityName {
    fn severity_name(&self) -> &'static str;
}

impl SeverityName for Diagnostic {
    fn severity_name(&self) -> &'static str {
        match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        }
    }
}
