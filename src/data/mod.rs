//! Data input: the sample set ([`Dataset`]) and every file form it is read
//! from or written to.
//!
//! | file | module | read | write |
//! |---|---|---|---|
//! | ALTA text (`.dat`, `.txt`, any unknown extension on reading) | [`alta`] | yes | yes |
//! | CSV (`.csv`) | [`csv`] | yes | yes |
//! | ratbrdf binary data (`.rbdata`) | [`rbdata`] | yes | yes |
//! | MERL BRDF database (`.binary`) | [`merl`] | yes | no |
//!
//! [`read_data`] and [`write_data`] pick the form from the extension
//! ([`DataFormat`]); [`convert`](convert::convert) changes form and
//! parametrization. This layer depends on nothing of the fitting engine:
//! only on `crate::error`, `crate::io` and the evaluator crate.
//!
//! A new data format is a new file here with a reader returning a
//! [`Dataset`] (errors as [`crate::Error::Parse`] with file and line), a
//! variant of [`DataFormat`], and its arm in `formats.rs`.

pub mod alta;
pub mod convert;
pub mod csv;
mod dataset;
mod formats;
pub mod merl;
pub mod rbdata;

pub use alta::{
    input_param_by_name, looks_like_alta_binary, parse_alta, parse_alta_binary, read_alta, sample_location, write_alta,
};
pub use dataset::Dataset;
pub use formats::{read_data, read_data_with, write_data, DataFormat};
