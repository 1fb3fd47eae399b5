//! The string table of a compiled shader: string values are `i32` ids.
//!
//! Imports nothing of the crate.

use std::sync::RwLock;

/// The string table of a compiled shader: string values are `i32` ids into
/// it (see `abi`). Append-only, so an id stays valid for the life of the
/// shader; generated code reads it (through shims) to resolve a string
/// that is not a compile-time constant, e.g. a `string` parameter naming a
/// noise kind. Readers take a shared lock and never allocate.
#[derive(Debug, Default)]
pub struct StringTable(RwLock<Vec<String>>);

impl StringTable {
    /// The id of `s`, adding it if new (equal strings get equal ids).
    pub fn intern(&self, s: &str) -> i32 {
        if let Some(i) = self.find(s) {
            return i;
        }
        let mut t = self.0.write().unwrap_or_else(|p| p.into_inner());
        match t.iter().position(|x| x == s) {
            Some(i) => i as i32,
            None => {
                t.push(s.to_owned());
                t.len() as i32 - 1
            }
        }
    }

    fn find(&self, s: &str) -> Option<i32> {
        let t = self.0.read().unwrap_or_else(|p| p.into_inner());
        t.iter().position(|x| x == s).map(|i| i as i32)
    }

    /// Calls `f` with the string of id `id` (`None` for an id not in the
    /// table), under a shared lock.
    pub fn with<R>(&self, id: i32, f: impl FnOnce(Option<&str>) -> R) -> R {
        let t = self.0.read().unwrap_or_else(|p| p.into_inner());
        f(usize::try_from(id).ok().and_then(|i| t.get(i)).map(String::as_str))
    }

    /// As [`StringTable::with`] for two ids; a missing id reads as "".
    pub fn with2<R>(&self, a: i32, b: i32, f: impl FnOnce(&str, &str) -> R) -> R {
        let t = self.0.read().unwrap_or_else(|p| p.into_inner());
        let get = |id: i32| usize::try_from(id).ok().and_then(|i| t.get(i)).map_or("", String::as_str);
        f(get(a), get(b))
    }

    /// The string of id `id`, copied.
    pub fn get(&self, id: i32) -> Option<String> {
        self.with(id, |s| s.map(str::to_owned))
    }
}
