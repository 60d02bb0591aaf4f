//! The command line: one file per verb (its clap arguments and the calls
//! into the library), the value enums the verbs share, and the progress
//! display. The library never prints; everything printed is printed here.

pub mod batch;
pub mod compare;
pub mod convert;
pub mod convert_model;
pub mod eval;
pub mod export;
pub mod fit;
pub mod moments;
pub mod pack;
pub mod progress;
pub mod report;
pub mod shared;
pub mod values;
pub mod view;
