//! Helpers shared by the workspace's tests, behind the `testkit` feature (off by default, not
//! part of the wire contract): the random mutations that the fuzz-style tests apply to valid
//! messages and files (bytes flipped, cut, inserted or removed, numbers replaced by extreme
//! ones).
use proptest::prelude::*;

/// One mutation of a valid message or file. Indices are taken modulo the length, so any
/// value applies to any text.
#[derive(Debug, Clone)]
pub enum Mutation {
    /// XOR the byte at the index with the value (made odd, so the byte always changes).
    Flip(usize, u8),
    /// Cut the text at the index.
    Cut(usize),
    /// Insert the bytes at the index (modulo the length + 1).
    Insert(usize, Vec<u8>),
    /// Remove up to this many bytes from the index.
    Remove(usize, usize),
    /// Replace the n-th number (modulo their count) with this text.
    Number(usize, String),
}

/// What [`Mutation::Number`] counts as a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Numbers {
    /// A JSON number: `-` or a digit, then digits, `.`, `e`, `E`, `+` and `-`.
    Json,
    /// A run of digits and dots (the header numbers of map files).
    Digits,
}

impl Numbers {
    fn starts(self, b: u8) -> bool {
        match self {
            Numbers::Json => b == b'-' || b.is_ascii_digit(),
            Numbers::Digits => b.is_ascii_digit(),
        }
    }

    fn continues(self, b: u8) -> bool {
        match self {
            Numbers::Json => b.is_ascii_digit() || b".eE+-".contains(&b),
            Numbers::Digits => b.is_ascii_digit() || b == b'.',
        }
    }
}

/// Any [`Mutation`], its numbers replaced by values of `extreme`.
pub fn mutation(extreme: impl Strategy<Value = String> + 'static) -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Flip(i, b)),
        any::<usize>().prop_map(Mutation::Cut),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..8)).prop_map(|(i, v)| Mutation::Insert(i, v)),
        (any::<usize>(), 1usize..6).prop_map(|(i, n)| Mutation::Remove(i, n)),
        (any::<usize>(), extreme).prop_map(|(i, s)| Mutation::Number(i, s)),
    ]
}

/// `b` with `m` applied, numbers as `numbers` says. Empty input (mutations compose, and an
/// earlier cut may leave nothing to index into): an insert gives its bytes, the rest nothing.
pub fn apply(mut b: Vec<u8>, m: &Mutation, numbers: Numbers) -> Vec<u8> {
    let n = b.len();
    if n == 0 {
        return match m {
            Mutation::Insert(_, v) => v.clone(),
            _ => b,
        };
    }
    match m {
        Mutation::Flip(i, x) => b[i % n] ^= x | 1,
        Mutation::Cut(i) => b.truncate(i % n),
        Mutation::Insert(i, v) => {
            let at = i % (n + 1);
            b.splice(at..at, v.iter().copied());
        }
        Mutation::Remove(i, k) => {
            let at = i % n;
            b.drain(at..(at + k).min(n));
        }
        Mutation::Number(i, s) => {
            // The byte ranges of the numbers in the text.
            let mut spans = Vec::new();
            let mut j = 0;
            while j < n {
                if numbers.starts(b[j]) {
                    let st = j;
                    j += 1;
                    while j < n && numbers.continues(b[j]) {
                        j += 1;
                    }
                    spans.push((st, j));
                } else {
                    j += 1;
                }
            }
            if !spans.is_empty() {
                let (st, en) = spans[i % spans.len()];
                b.splice(st..en, s.bytes());
            }
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_found_by_their_syntax() {
        let m = Mutation::Number(1, "X".into());
        assert_eq!(apply(b"a -1.5e3 b 7".to_vec(), &m, Numbers::Json), b"a -1.5e3 b X");
        assert_eq!(apply(b"a -1.5e3 b 7".to_vec(), &m, Numbers::Digits), b"a -1.5eX b 7");
        assert_eq!(apply(Vec::new(), &Mutation::Insert(3, vec![1]), Numbers::Json), vec![1]);
        assert!(apply(Vec::new(), &Mutation::Cut(3), Numbers::Json).is_empty());
    }
}
