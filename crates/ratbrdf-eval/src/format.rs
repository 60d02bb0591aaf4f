//! Versioned model files: JSON (readable) and compact binary (`.rbrdf`).
//!
//! Both encodings serialise the same dedicated file type, [`ModelFileV1`],
//! which is kept separate from the in-memory [`Model`] so that the in-memory
//! type can evolve while old files keep decoding. The layout is specified in
//! `docs/format.md`.
//!
//! * JSON: an object `{"format": "ratbrdf-model", "version": 1, ...}`.
//! * Binary: the 8-byte magic `RBRDF\0\r\n`, a little-endian `u16` format
//!   version, then the bincode 2 (standard configuration: little endian,
//!   variable-length integers) serde encoding of [`ModelFileV1`].
//!
//! ```
//! # use ratbrdf_eval::format::{decode, encode_binary, encode_json};
//! # fn demo(m: &ratbrdf_eval::Model) {
//! let bytes = encode_binary(m).unwrap();
//! assert_eq!(&decode(&bytes).unwrap(), m);
//! let text = encode_json(m).unwrap();
//! assert_eq!(&decode(text.as_bytes()).unwrap(), m);
//! # }
//! ```

use crate::basis::Basis;
use crate::model::{Channel, ChannelStats, DomainMap, Model, OutputUnit, Poly, Prefactor};
use crate::param::Parametrization;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Magic bytes opening a binary model file.
pub const MAGIC: &[u8; 8] = b"RBRDF\0\r\n";
/// Current model file version.
pub const VERSION: u16 = 1;
/// The `format` field of JSON model files.
pub const JSON_FORMAT_TAG: &str = "ratbrdf-model";

/// Why a model file could not be decoded.
#[derive(Debug, Error)]
pub enum FormatError {
    /// Neither the binary magic, a JSON object nor an ALTA function header was found.
    #[error("not a ratbrdf model file (no magic header, not JSON, not an ALTA function file)")]
    NotAModel,
    /// A version this build does not read.
    #[error("unsupported model file version {0} (this build reads up to {VERSION})")]
    Version(u32),
    /// The JSON text is malformed.
    #[error("invalid JSON model: {0}")]
    Json(#[from] serde_json::Error),
    /// The binary payload is malformed.
    #[error("invalid binary model: {0}")]
    Binary(String),
    /// The content decoded but is inconsistent.
    #[error("inconsistent model: {0}")]
    Invalid(String),
    /// A malformed ALTA function file ([`crate::alta`]): truncated, counts
    /// the rows do not hold, rows of the wrong width, inconsistent header.
    #[error("ALTA function file, line {line}: {msg}")]
    Alta {
        /// 1-based line of the problem.
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// A well-formed ALTA function file that no ratbrdf model expresses
    /// (a nonlinear class, a parametrization without a map).
    #[error("ALTA function file, line {line}: {msg}")]
    AltaUnsupported {
        /// 1-based line that names what is not supported.
        line: usize,
        /// What is not supported, and why.
        msg: String,
    },
}

/// One polynomial as stored in a file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolyV1 {
    /// Multi-indices, one `Vec` of per-dimension degrees per term.
    pub indices: Vec<Vec<u32>>,
    /// Coefficients, one per multi-index.
    pub coeffs: Vec<f64>,
}

/// One channel as stored in a file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelV1 {
    /// Channel name.
    pub name: String,
    /// Numerator `P`.
    pub p: PolyV1,
    /// Denominator `Q`.
    pub q: PolyV1,
    /// Max absolute error at fitting time.
    pub linf: f64,
    /// RMS error at fitting time.
    pub l2: f64,
    /// Samples checked at fitting time.
    pub samples: u64,
}

/// Version 1 of the model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelFileV1 {
    /// Always [`JSON_FORMAT_TAG`].
    pub format: String,
    /// Always 1.
    pub version: u32,
    /// Fitting parametrization.
    pub parametrization: Parametrization,
    /// Polynomial basis.
    pub basis: Basis,
    /// Numerator prefactor.
    pub prefactor: Prefactor,
    /// Domain box lower corner.
    pub domain_min: Vec<f64>,
    /// Domain box upper corner.
    pub domain_max: Vec<f64>,
    /// What the fitted values are.
    pub output: OutputUnit,
    /// Channels.
    pub channels: Vec<ChannelV1>,
    /// Provenance key/value pairs (tolerance, source, tool version...).
    pub meta: Vec<(String, String)>,
}

impl From<&Model> for ModelFileV1 {
    fn from(m: &Model) -> Self {
        let poly = |p: &Poly| PolyV1 { indices: p.indices.clone(), coeffs: p.coeffs.clone() };
        ModelFileV1 {
            format: JSON_FORMAT_TAG.into(),
            version: 1,
            parametrization: m.parametrization,
            basis: m.basis,
            prefactor: m.prefactor,
            domain_min: m.domain.min.clone(),
            domain_max: m.domain.max.clone(),
            output: m.output,
            channels: m
                .channels
                .iter()
                .map(|c| ChannelV1 {
                    name: c.name.clone(),
                    p: poly(&c.p),
                    q: poly(&c.q),
                    linf: c.stats.linf,
                    l2: c.stats.l2,
                    samples: c.stats.samples as u64,
                })
                .collect(),
            meta: m.meta.clone(),
        }
    }
}

impl ModelFileV1 {
    /// Converts into the in-memory model, checking consistency.
    pub fn into_model(self) -> Result<Model, FormatError> {
        if self.version != 1 {
            return Err(FormatError::Version(self.version));
        }
        let poly = |p: PolyV1| Poly { indices: p.indices, coeffs: p.coeffs };
        let m = Model {
            parametrization: self.parametrization,
            basis: self.basis,
            prefactor: self.prefactor,
            domain: DomainMap { min: self.domain_min, max: self.domain_max },
            output: self.output,
            channels: self
                .channels
                .into_iter()
                .map(|c| Channel {
                    name: c.name,
                    p: poly(c.p),
                    q: poly(c.q),
                    stats: ChannelStats { linf: c.linf, l2: c.l2, samples: c.samples as usize },
                })
                .collect(),
            meta: self.meta,
        };
        m.check().map_err(FormatError::Invalid)?;
        Ok(m)
    }
}

/// Encodes a model as pretty-printed JSON.
pub fn encode_json(m: &Model) -> Result<String, FormatError> {
    // Never write a file that would not decode (a NaN statistic became `null`).
    m.check().map_err(FormatError::Invalid)?;
    Ok(serde_json::to_string_pretty(&ModelFileV1::from(m))?)
}

/// Encodes a model in the binary format (magic, version, bincode payload).
pub fn encode_binary(m: &Model) -> Result<Vec<u8>, FormatError> {
    m.check().map_err(FormatError::Invalid)?;
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&VERSION.to_le_bytes());
    let payload = bincode::serde::encode_to_vec(ModelFileV1::from(m), bincode::config::standard())
        .map_err(|e| FormatError::Binary(e.to_string()))?;
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Most bytes a binary model's payload may claim while it is decoded
/// (strings and sequences count their declared length before anything is
/// allocated): 256 MiB, about 30 times the largest model a 100-term,
/// 3-channel fit makes even with 6-D indices. A length prefix beyond it
/// (a corrupt or hostile file) is an error, not an allocation.
pub const MAX_DECODE_BYTES: usize = 1 << 28;

/// The message of a bincode decode error; a length prefix beyond the limit
/// is named as such.
pub(crate) fn decode_error_text(e: bincode::error::DecodeError, limit: usize) -> String {
    match e {
        bincode::error::DecodeError::LimitExceeded => format!(
            "a length prefix claims more memory than a file of this size can hold (limit {limit} bytes): \
             corrupt or truncated file"
        ),
        bincode::error::DecodeError::UnexpectedEnd { .. } => "the file ends before its data does (truncated)".into(),
        e => e.to_string(),
    }
}

/// Memory a payload may claim per byte of input in [`decode_bounded`]:
/// every claimed element is encoded in at least one byte, and the largest
/// element our payloads hold in memory per encoded byte is a `Vec` header
/// (24 bytes for an empty index list, encoded as one length byte) or a
/// string pair (48 bytes for two empty strings, two bytes). 64 leaves room.
pub const CLAIM_PER_INPUT_BYTE: usize = 64;

/// Decodes a bincode payload (standard configuration, serde) whose claims
/// (the declared lengths of strings and sequences, counted before anything
/// is allocated) may total at most `max` bytes and at most
/// [`CLAIM_PER_INPUT_BYTE`] times the payload's own length, rounded up to
/// a power of two (at least 64 KiB). A hostile length prefix below `max`
/// therefore fails as cleanly as one above it: a 15-byte file that claims
/// 3 GiB is refused, not allocated. `max` must be a power of two. Returns
/// the value and the bytes used, or the error's message.
pub fn decode_bounded<T: serde::de::DeserializeOwned>(bytes: &[u8], max: usize) -> Result<(T, usize), String> {
    debug_assert!(max.is_power_of_two());
    let want = bytes.len().saturating_mul(CLAIM_PER_INPUT_BYTE).clamp(1 << 16, max.max(1 << 16));
    fn run<T: serde::de::DeserializeOwned, const L: usize>(bytes: &[u8]) -> Result<(T, usize), String> {
        bincode::serde::decode_from_slice(bytes, bincode::config::standard().with_limit::<L>())
            .map_err(|e| decode_error_text(e, L))
    }
    macro_rules! limits {
        ($($n:literal)*) => {
            $( if want <= (1usize << $n) { return run::<T, { 1usize << $n }>(bytes); } )*
        };
    }
    limits!(16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34);
    run::<T, { 1usize << 35 }>(bytes)
}

/// Decodes a model file, recognised by its first bytes: binary (the
/// magic), JSON (a `{`), or an ALTA rational function file (the line
/// `#ALTA FUNC HEADER`, read by [`crate::alta::parse`] with its default
/// options).
pub fn decode(bytes: &[u8]) -> Result<Model, FormatError> {
    if crate::alta::is_alta_function(bytes) {
        let text = std::str::from_utf8(bytes).map_err(|e| {
            let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
            FormatError::Alta { line, msg: "not valid UTF-8 text".into() }
        })?;
        return crate::alta::parse(text, &crate::alta::ReadOptions::default());
    }
    if bytes.starts_with(MAGIC) {
        let rest = &bytes[MAGIC.len()..];
        if rest.len() < 2 {
            return Err(FormatError::Binary("truncated header".into()));
        }
        let version = u16::from_le_bytes([rest[0], rest[1]]);
        if version != VERSION {
            return Err(FormatError::Version(version as u32));
        }
        let (file, used): (ModelFileV1, usize) =
            decode_bounded(&rest[2..], MAX_DECODE_BYTES).map_err(FormatError::Binary)?;
        if used != rest.len() - 2 {
            return Err(FormatError::Binary(format!("{} trailing bytes", rest.len() - 2 - used)));
        }
        return file.into_model();
    }
    let text = std::str::from_utf8(bytes).map_err(|_| FormatError::NotAModel)?;
    if !text.trim_start().starts_with('{') {
        return Err(FormatError::NotAModel);
    }
    #[derive(Deserialize)]
    struct Head {
        format: String,
        version: u32,
    }
    let head: Head = serde_json::from_str(text)?;
    if head.format != JSON_FORMAT_TAG {
        return Err(FormatError::Invalid(format!(
            "JSON with format tag '{}', not '{JSON_FORMAT_TAG}'",
            head.format.chars().take(64).collect::<String>()
        )));
    }
    if head.version != 1 {
        return Err(FormatError::Version(head.version));
    }
    let file: ModelFileV1 = serde_json::from_str(text)?;
    file.into_model()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy() -> Model {
        Model {
            parametrization: Parametrization::Back,
            basis: Basis::Legendre,
            prefactor: Prefactor::CosLCosV,
            domain: DomainMap { min: vec![0.2, -1.0, -1.0], max: vec![1.1, 1.0, 1.0] },
            output: OutputUnit::InvSteradianCosineFactor,
            channels: vec![Channel {
                name: "0".into(),
                p: Poly { indices: vec![vec![0, 0, 0], vec![0, 0, 1]], coeffs: vec![1.5, -0.25] },
                q: Poly { indices: vec![vec![0, 0, 0]], coeffs: vec![2.0] },
                stats: ChannelStats { linf: 0.4, l2: 0.1, samples: 10 },
            }],
            meta: vec![("dt".into(), "0.5".into())],
        }
    }

    #[test]
    fn round_trips() {
        let m = toy();
        assert_eq!(decode(&encode_binary(&m).unwrap()).unwrap(), m);
        assert_eq!(decode(encode_json(&m).unwrap().as_bytes()).unwrap(), m);
    }

    #[test]
    fn rejects_garbage_and_versions() {
        assert!(matches!(decode(b"hello"), Err(FormatError::NotAModel)));
        let mut b = encode_binary(&toy()).unwrap();
        b[8] = 9;
        assert!(matches!(decode(&b), Err(FormatError::Version(9))));
        let b = encode_binary(&toy()).unwrap();
        assert!(decode(&b[..b.len() - 3]).is_err());
        let j = encode_json(&toy()).unwrap().replace("\"version\": 1", "\"version\": 7");
        assert!(matches!(decode(j.as_bytes()), Err(FormatError::Version(7))));
    }
}
