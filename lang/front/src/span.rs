//! Source positions.
//!
//! Every source file loaded for a compilation (the main file and each
//! `#include`d file) is registered in one [`SourceMap`], which gives it a
//! contiguous range of *global* byte positions, like rustc's `BytePos`.
//! A [`Span`] is a pair of global positions, so it is 8 bytes, `Copy`, and
//! names its file implicitly; the parser's locations (lalrpop `Loc`) are
//! global positions too. After macro expansion a token keeps the span of the
//! text it came from (the macro body for expanded tokens), so diagnostics
//! always point into a real file at a real line.
//!
//! Invariant: `lo <= hi`, and both lie inside the range of one file (or the
//! span is [`Span::DUMMY`]).

/// A half-open range `[lo, hi)` of global byte positions.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Span {
    pub lo: u32,
    pub hi: u32,
}

impl Span {
    /// A span that points nowhere (synthesized code).
    pub const DUMMY: Span = Span { lo: 0, hi: 0 };

    pub fn new(lo: u32, hi: u32) -> Span {
        debug_assert!(lo <= hi);
        Span { lo, hi }
    }

    /// The smallest span covering both (assumes both lie in one file).
    pub fn to(self, other: Span) -> Span {
        if self == Span::DUMMY {
            return other;
        }
        if other == Span::DUMMY {
            return self;
        }
        Span { lo: self.lo.min(other.lo), hi: self.hi.max(other.hi) }
    }

    pub fn is_dummy(self) -> bool {
        self == Span::DUMMY
    }
}

/// Index of a file in a [`SourceMap`].
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FileId(pub u32);

/// One loaded source file.
#[derive(Clone, Debug)]
pub struct SourceFile {
    /// The name shown in diagnostics (the path as given or as found).
    pub name: String,
    pub text: String,
    /// Global position of the file's first byte.
    pub base: u32,
    /// Byte offsets (within the file) of the start of each line.
    pub line_starts: Vec<u32>,
}

/// All files of one compilation. Position 0 is reserved for
/// [`Span::DUMMY`]; the first file starts at base 1.
#[derive(Clone, Debug, Default)]
pub struct SourceMap {
    pub files: Vec<SourceFile>,
}

impl SourceMap {
    pub fn new() -> SourceMap {
        SourceMap::default()
    }

    /// Registers a file and returns its id. Fails if the global position
    /// space (4 GiB) would overflow.
    pub fn add(&mut self, name: impl Into<String>, text: impl Into<String>) -> Result<FileId, String> {
        let name = name.into();
        let text = text.into();
        let base = match self.files.last() {
            Some(f) => f.base as u64 + f.text.len() as u64 + 1,
            None => 1,
        };
        if base + text.len() as u64 + 1 >= u32::MAX as u64 {
            return Err(format!("{name}: the sources of this compilation exceed 4 GiB"));
        }
        let mut line_starts = vec![0u32];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i as u32 + 1));
        let id = FileId(self.files.len() as u32);
        self.files.push(SourceFile { name, text, base: base as u32, line_starts });
        Ok(id)
    }

    pub fn file(&self, id: FileId) -> &SourceFile {
        &self.files[id.0 as usize]
    }

    /// The file that holds global position `pos`, if any.
    pub fn file_of(&self, pos: u32) -> Option<FileId> {
        let i = self.files.partition_point(|f| f.base <= pos);
        if i == 0 {
            return None;
        }
        let f = &self.files[i - 1];
        if (pos - f.base) as usize <= f.text.len() { Some(FileId(i as u32 - 1)) } else { None }
    }

    /// A span covering `[start, end)` bytes of file `id`.
    pub fn span(&self, id: FileId, start: usize, end: usize) -> Span {
        let base = self.file(id).base;
        Span::new(base + start as u32, base + end as u32)
    }

    /// (file, 1-based line, 1-based column in characters) of a position.
    pub fn location(&self, pos: u32) -> Option<(FileId, usize, usize)> {
        let id = self.file_of(pos)?;
        let f = self.file(id);
        let off = pos - f.base;
        let line = f.line_starts.partition_point(|&s| s <= off) - 1;
        let line_start = f.line_starts[line] as usize;
        let end = (off as usize).min(f.text.len());
        let col = f.text.get(line_start..end).map(|s| s.chars().count()).unwrap_or(end - line_start);
        Some((id, line + 1, col + 1))
    }

    /// The source text under a span ("" for a dummy or invalid span).
    pub fn snippet(&self, span: Span) -> &str {
        let Some(id) = self.file_of(span.lo) else { return "" };
        let f = self.file(id);
        let lo = (span.lo - f.base) as usize;
        let hi = (span.hi.saturating_sub(f.base) as usize).min(f.text.len());
        f.text.get(lo..hi).unwrap_or("")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_map_back_to_file_line_col() {
        let mut sm = SourceMap::new();
        let a = sm.add("a.osl", "ab\ncd\n").unwrap();
        let b = sm.add("b.h", "x\n  y").unwrap();
        let s = sm.span(b, 4, 5);
        assert_eq!(sm.snippet(s), "y");
        assert_eq!(sm.location(s.lo), Some((b, 2, 3)));
        assert_eq!(sm.location(sm.span(a, 3, 4).lo), Some((a, 2, 1)));
        assert_eq!(sm.location(0), None);
    }
}
