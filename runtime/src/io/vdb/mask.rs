//! The bit masks of OpenVDB's nodes (`util/NodeMasks.h`): which slots hold
//! children, which values are active. Shared by the tree reader
//! ([`super::tree`]) and the value decoder ([`super::compression`]), which
//! reads a selection mask; it imports neither.

use super::error::Problem;
use super::input::Input;

/// A bit mask over the slots of a node (OpenVDB `NodeMask`, u64 words, bit
/// `i % 64` of word `i / 64`).
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    words: Vec<u64>,
}

impl Mask {
    pub fn new(size: usize) -> Self {
        Mask { words: vec![0; size.div_ceil(64)] }
    }
    pub(crate) fn read(inp: &mut Input, size: usize, what: &str) -> Result<Self, Problem> {
        let b = inp.bytes(size / 8, what)?;
        let words = b.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect();
        Ok(Mask { words })
    }
    pub fn is_on(&self, i: usize) -> bool {
        self.words[i / 64] >> (i % 64) & 1 != 0
    }
    pub fn count_on(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }
    /// Indices of the set bits, increasing.
    pub fn iter_on(&self) -> impl Iterator<Item = usize> + '_ {
        self.words.iter().enumerate().flat_map(|(wi, &w)| {
            let mut w = w;
            std::iter::from_fn(move || {
                if w == 0 {
                    return None;
                }
                let b = w.trailing_zeros() as usize;
                w &= w - 1;
                Some(wi * 64 + b)
            })
        })
    }
}
