//! Scene packs (`.rbpack`): several named materials, each a model, in one file.
//!
//! A renderer loads a pack once and looks materials up by name:
//!
//! ```
//! use ratbrdf_eval::pack::{decode, encode, Pack};
//! # let m = ratbrdf_eval::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference-model.rbrdf"))?;
//! // `ratbrdf pack scene.toml -o scene.rbpack` writes one; `pack::load("scene.rbpack")` reads it.
//! let pack = Pack::new(vec![("tape".to_string(), m)])?;
//! let bytes = encode(&pack)?;
//! let back = decode(&bytes)?;
//! let tape = back.get("tape").expect("packed above");
//! let fr = tape.evaluator().eval(0, [0.0, 0.0, 1.0], [0.3, 0.0, 0.954]);
//! assert!(fr.is_finite());
//! assert_eq!(back.names().collect::<Vec<_>>(), ["tape"]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Layout
//! The 8-byte magic `RBPACK\0\n`, a little-endian `u16` pack version
//! ([`VERSION`]), then the bincode 2 (standard configuration: little endian,
//! variable-length integers) serde encoding of [`PackFileV1`]: a format tag,
//! the version again, and the list of `(name, model)` pairs, each model a
//! [`ModelFileV1`] exactly as in a binary model file (without that file's own
//! magic and version). `docs/format.md` specifies it byte by byte. Decoding
//! checks the magic, the version, that the payload is consumed exactly, that
//! names are unique and non-empty, and every model's consistency.

use crate::format::{FormatError, ModelFileV1};
use crate::model::Model;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Magic bytes opening a pack file.
pub const MAGIC: &[u8; 8] = b"RBPACK\0\n";
/// Current pack file version.
pub const VERSION: u16 = 1;
/// The `format` field of [`PackFileV1`].
pub const FORMAT_TAG: &str = "ratbrdf-pack";

/// Why a pack could not be built, encoded or decoded.
#[derive(Debug, Error)]
pub enum PackError {
    /// The bytes do not start with [`MAGIC`].
    #[error("not a ratbrdf pack (the file does not start with the RBPACK magic)")]
    NotAPack,
    /// A pack version this build does not read.
    #[error("unsupported pack version {0} (this build reads version {VERSION})")]
    Version(u32),
    /// The bincode payload is malformed or truncated.
    #[error("invalid pack payload: {0}")]
    Binary(String),
    /// A material's model is inconsistent.
    #[error("material '{name}': {source}")]
    Model {
        /// Material name.
        name: String,
        /// What is wrong with its model.
        source: FormatError,
    },
    /// The material list is unusable (empty or duplicate name, no material).
    #[error("invalid pack: {0}")]
    Invalid(String),
}

/// A pack file that could not be loaded.
#[derive(Debug, Error)]
pub enum PackLoadError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// File path.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The file was read but is not a valid pack.
    #[error("{path}: {source}")]
    Format {
        /// File path.
        path: PathBuf,
        /// Underlying error.
        source: PackError,
    },
}

/// One `(name, model)` pair as stored in a pack.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaterialV1 {
    /// Material name, unique within the pack.
    pub name: String,
    /// The model, as in a version-1 model file.
    pub model: ModelFileV1,
}

/// Version 1 of the pack payload.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackFileV1 {
    /// Always [`FORMAT_TAG`].
    pub format: String,
    /// Always 1.
    pub version: u32,
    /// The materials, in pack order.
    pub materials: Vec<MaterialV1>,
}

/// Named materials, in order; names are unique and non-empty.
#[derive(Clone, Debug, PartialEq)]
pub struct Pack {
    materials: Vec<(String, Model)>,
}

impl Pack {
    /// A pack of the given materials. Errors for no material, an empty or
    /// duplicate name, or an inconsistent model.
    pub fn new(materials: Vec<(String, Model)>) -> Result<Pack, PackError> {
        if materials.is_empty() {
            return Err(PackError::Invalid("no material".into()));
        }
        for (i, (name, model)) in materials.iter().enumerate() {
            if name.is_empty() {
                return Err(PackError::Invalid(format!("material {i} has an empty name")));
            }
            if materials[..i].iter().any(|(n, _)| n == name) {
                return Err(PackError::Invalid(format!("material name '{name}' appears twice")));
            }
            model.check().map_err(|e| PackError::Model { name: name.clone(), source: FormatError::Invalid(e) })?;
        }
        Ok(Pack { materials })
    }

    /// The material called `name`.
    pub fn get(&self, name: &str) -> Option<&Model> {
        self.materials.iter().find(|(n, _)| n == name).map(|(_, m)| m)
    }

    /// Material names, in pack order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.materials.iter().map(|(n, _)| n.as_str())
    }

    /// The `(name, model)` pairs, in pack order.
    pub fn materials(&self) -> &[(String, Model)] {
        &self.materials
    }

    /// Number of materials.
    pub fn len(&self) -> usize {
        self.materials.len()
    }

    /// Always false: a pack has at least one material.
    pub fn is_empty(&self) -> bool {
        self.materials.is_empty()
    }

    /// The pairs, consuming the pack.
    pub fn into_materials(self) -> Vec<(String, Model)> {
        self.materials
    }
}

/// Most bytes a pack's payload may claim while it is decoded: 1 GiB (a
/// scene of thousands of materials stays far below it). A length prefix
/// beyond it is an error, not an allocation.
pub const MAX_DECODE_BYTES: usize = 1 << 30;

/// Encodes a pack: magic, version, bincode payload.
pub fn encode(pack: &Pack) -> Result<Vec<u8>, PackError> {
    let file = PackFileV1 {
        format: FORMAT_TAG.into(),
        version: VERSION as u32,
        materials: pack
            .materials
            .iter()
            .map(|(name, m)| MaterialV1 { name: name.clone(), model: ModelFileV1::from(m) })
            .collect(),
    };
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&VERSION.to_le_bytes());
    let payload = bincode::serde::encode_to_vec(&file, bincode::config::standard())
        .map_err(|e| PackError::Binary(e.to_string()))?;
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Decodes a pack, checking magic, version, payload length, names and models.
pub fn decode(bytes: &[u8]) -> Result<Pack, PackError> {
    let rest = bytes.strip_prefix(MAGIC.as_slice()).ok_or(PackError::NotAPack)?;
    if rest.len() < 2 {
        return Err(PackError::Binary("truncated header (no version)".into()));
    }
    let version = u16::from_le_bytes([rest[0], rest[1]]);
    if version != VERSION {
        return Err(PackError::Version(version as u32));
    }
    let body = &rest[2..];
    // Length prefixes are checked against the limit (and the input's size)
    // before anything is allocated.
    let (file, used): (PackFileV1, usize) =
        crate::format::decode_bounded(body, MAX_DECODE_BYTES).map_err(PackError::Binary)?;
    if used != body.len() {
        return Err(PackError::Binary(format!("{} trailing bytes", body.len() - used)));
    }
    if file.format != FORMAT_TAG {
        return Err(PackError::Binary(format!("format tag '{}' instead of '{FORMAT_TAG}'", file.format)));
    }
    if file.version != VERSION as u32 {
        return Err(PackError::Version(file.version));
    }
    let mut materials = Vec::with_capacity(file.materials.len());
    for m in file.materials {
        let model = m.model.into_model().map_err(|source| PackError::Model { name: m.name.clone(), source })?;
        materials.push((m.name, model));
    }
    Pack::new(materials)
}

/// Reads and decodes a pack file.
pub fn load(path: impl AsRef<Path>) -> Result<Pack, PackLoadError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| PackLoadError::Io { path: path.into(), source })?;
    decode(&bytes).map_err(|source| PackLoadError::Format { path: path.into(), source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Channel, ChannelStats, DomainMap, OutputUnit, Poly, Prefactor};
    use crate::{Basis, Parametrization};

    fn toy(c0: f64) -> Model {
        Model {
            parametrization: Parametrization::Back,
            basis: Basis::Chebyshev,
            prefactor: Prefactor::CosLCosV,
            domain: DomainMap { min: vec![0.2, -1.0, -1.0], max: vec![1.1, 1.0, 1.0] },
            output: OutputUnit::InvSteradian,
            channels: vec![Channel {
                name: "0".into(),
                p: Poly { indices: vec![vec![0, 0, 0], vec![0, 0, 1]], coeffs: vec![c0, -0.25] },
                q: Poly { indices: vec![vec![0, 0, 0]], coeffs: vec![2.0] },
                stats: ChannelStats { linf: 0.4, l2: 0.1, samples: 10 },
            }],
            meta: vec![],
        }
    }

    #[test]
    fn round_trip_and_lookup() {
        let p = Pack::new(vec![("a".into(), toy(1.0)), ("b".into(), toy(2.0))]).unwrap();
        let bytes = encode(&p).unwrap();
        assert_eq!(&bytes[..8], b"RBPACK\0\n");
        assert_eq!(&bytes[8..10], &[1, 0]);
        let q = decode(&bytes).unwrap();
        assert_eq!(q, p);
        assert_eq!(q.names().collect::<Vec<_>>(), ["a", "b"]);
        assert_eq!(q.get("b").unwrap().channels[0].p.coeffs[0], 2.0);
        assert!(q.get("c").is_none());
    }

    #[test]
    fn layout_is_header_tag_version_then_model_payloads() {
        let (a, b) = (toy(1.0), toy(2.0));
        let bytes = encode(&Pack::new(vec![("a".into(), a.clone()), ("bb".into(), b.clone())]).unwrap()).unwrap();
        let mut want = b"RBPACK\0\n\x01\x00\x0cratbrdf-pack\x01\x02".to_vec();
        want.extend_from_slice(b"\x01a");
        want.extend_from_slice(&crate::format::encode_binary(&a).unwrap()[10..]);
        want.extend_from_slice(b"\x02bb");
        want.extend_from_slice(&crate::format::encode_binary(&b).unwrap()[10..]);
        assert_eq!(bytes, want);
    }

    #[test]
    fn rejects_bad_input() {
        let p = Pack::new(vec![("a".into(), toy(1.0))]).unwrap();
        let bytes = encode(&p).unwrap();
        assert!(matches!(decode(b"RBRDF\0\r\n\x01\x00"), Err(PackError::NotAPack)));
        let mut b = bytes.clone();
        b[8] = 2;
        assert!(matches!(decode(&b), Err(PackError::Version(2))));
        assert!(matches!(decode(&bytes[..bytes.len() - 1]), Err(PackError::Binary(_))));
        let mut b = bytes.clone();
        b.push(0);
        assert!(matches!(decode(&b), Err(PackError::Binary(_))));
        assert!(Pack::new(vec![]).is_err());
        assert!(Pack::new(vec![("a".into(), toy(1.0)), ("a".into(), toy(2.0))]).is_err());
        assert!(Pack::new(vec![("".into(), toy(1.0))]).is_err());
        let mut bad = toy(1.0);
        bad.channels[0].q.coeffs.clear();
        assert!(matches!(Pack::new(vec![("x".into(), bad)]), Err(PackError::Model { .. })));
    }
}
