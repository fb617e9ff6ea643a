//! Content hashing with typed digests: a [`TaskKey`] names a task's result, a
//! [`FileHash`] the bytes of a file, a [`ContentHash`] the meaning of parsed input (what
//! a scene describes, not how its YAML is formatted). They can't be mixed up.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::fmt;

macro_rules! digest_type {
    ($(#[$doc:meta])* $name:ident, $prefix:literal) => {
        $(#[$doc])*
        #[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub struct $name(pub [u8; 32]);

        impl $name {
            pub fn hex(&self) -> String {
                to_hex(&self.0)
            }
            pub(crate) fn parse(s: &str) -> Option<Self> {
                from_hex(s).map($name)
            }
            /// The first 12 hex digits, for display.
            pub(crate) fn short(&self) -> String {
                self.hex()[..12].to_string()
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(&self.hex())
            }
        }

        impl fmt::Debug for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, concat!($prefix, "({})"), self.short())
            }
        }

        impl Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(&self.hex())
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = String::deserialize(d)?;
                $name::parse(&s).ok_or_else(|| serde::de::Error::custom(concat!("expected a 64-digit hex ", stringify!($name))))
            }
        }
    };
}

digest_type!(
    /// The identity of a task's result: SHA-256 of everything the task reads.
    TaskKey,
    "TaskKey"
);
digest_type!(
    /// SHA-256 of a file's bytes.
    FileHash,
    "FileHash"
);
digest_type!(
    /// SHA-256 of parsed content in a canonical form.
    ContentHash,
    "ContentHash"
);

fn to_hex(b: &[u8]) -> String {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut s = String::with_capacity(b.len() * 2);
    for x in b {
        s.push(DIGITS[(x >> 4) as usize] as char);
        s.push(DIGITS[(x & 15) as usize] as char);
    }
    s
}

fn from_hex(s: &str) -> Option<[u8; 32]> {
    if s.len() != 64 {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, chunk) in s.as_bytes().chunks(2).enumerate() {
        let d = |c: u8| (c as char).to_digit(16);
        out[i] = (d(chunk[0])? * 16 + d(chunk[1])?) as u8;
    }
    Some(out)
}

pub(crate) fn sha256(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

pub(crate) fn file_hash(bytes: &[u8]) -> FileHash {
    FileHash(sha256(bytes))
}

/// Hashes a value through its canonical JSON (struct fields in declaration order, maps
/// as BTreeMaps): the value is the explicit list of what goes into the digest. -0.0 is
/// written as 0.0, as [`Canonical::f64`] hashes it: the same number, the same key.
pub(crate) fn hash_json<T: Serialize>(value: &T) -> [u8; 32] {
    let mut bytes = Vec::with_capacity(256);
    value
        .serialize(&mut serde_json::Serializer::with_formatter(
            &mut bytes,
            CanonicalFloats,
        ))
        .expect("hash inputs serialise");
    sha256(&bytes)
}

/// serde_json's compact output, with negative zero written as zero.
struct CanonicalFloats;

impl serde_json::ser::Formatter for CanonicalFloats {
    fn write_f64<W: ?Sized + std::io::Write>(&mut self, w: &mut W, v: f64) -> std::io::Result<()> {
        let v = if v == 0.0 { 0.0 } else { v };
        serde_json::ser::CompactFormatter.write_f64(w, v)
    }
    fn write_f32<W: ?Sized + std::io::Write>(&mut self, w: &mut W, v: f32) -> std::io::Result<()> {
        let v = if v == 0.0 { 0.0 } else { v };
        serde_json::ser::CompactFormatter.write_f32(w, v)
    }
}

/// A streaming hasher for canonical binary forms (geometry).
pub(crate) struct Canonical(Sha256);

impl Default for Canonical {
    fn default() -> Self {
        Canonical(Sha256::new())
    }
}

impl Canonical {
    pub(crate) fn tag(&mut self, s: &str) -> &mut Self {
        self.0.update((s.len() as u64).to_le_bytes());
        self.0.update(s.as_bytes());
        self
    }
    pub(crate) fn u64(&mut self, v: u64) -> &mut Self {
        self.0.update(v.to_le_bytes());
        self
    }
    pub(crate) fn f64(&mut self, v: f64) -> &mut Self {
        // -0.0 and 0.0 mean the same position.
        let v = if v == 0.0 { 0.0 } else { v };
        self.0.update(v.to_bits().to_le_bytes());
        self
    }
    pub(crate) fn f32(&mut self, v: f32) -> &mut Self {
        self.f64(v as f64)
    }
    pub(crate) fn bytes(&mut self, b: &[u8]) -> &mut Self {
        self.u64(b.len() as u64);
        self.0.update(b);
        self
    }
    pub(crate) fn finish(self) -> ContentHash {
        ContentHash(self.0.finalize().into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_round_trips_and_types_print_their_kind() {
        let k = TaskKey(sha256(b"x"));
        assert_eq!(TaskKey::parse(&k.hex()), Some(k));
        assert!(format!("{k:?}").starts_with("TaskKey("));
        assert_eq!(TaskKey::parse("zz"), None);
    }

    #[test]
    fn negative_zero_hashes_as_zero_in_json_as_in_canonical() {
        assert_eq!(hash_json(&-0.0f64), hash_json(&0.0f64));
        assert_eq!(hash_json(&[-0.0f32]), hash_json(&[0.0f32]));
        // Inside parameters, as a task key sees them (a serde_json::Value).
        let v = |x: f64| serde_json::json!({ "at": [x, 1.5, -2.0] });
        assert_eq!(hash_json(&v(-0.0)), hash_json(&v(0.0)));
        assert_ne!(hash_json(&v(1e-300)), hash_json(&v(0.0)));
        // The rest of the output is serde_json's compact form, byte for byte.
        let x = (
            1.25f64,
            -3.0f64,
            "a",
            [1u32, 2],
            Option::<f64>::None,
            f64::NAN,
        );
        assert_eq!(hash_json(&x), sha256(&serde_json::to_vec(&x).unwrap()));
        let mut a = Canonical::default();
        a.f64(-0.0);
        let mut b = Canonical::default();
        b.f64(0.0);
        assert_eq!(a.finish(), b.finish());
    }
}
