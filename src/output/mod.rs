//! Outputs for renderers and other programs: model files, shaders, scene
//! packs.
//!
//! | output | file |
//! |---|---|
//! | model files by extension (`.json`, `.rbrdf`, `.brdf`/`.func`), and loading them | [`models`] |
//! | ALTA's rational-function text layout | [`alta_function`] |
//! | a model as one GLSL or WGSL function | [`shader`] |
//! | scene packs: the materials and channels a scene uses, pruned under an error budget | [`scene`] |
//! | one self-contained HTML page of models and data (plots, a lit sphere) | [`view`] |
//!
//! Every file is written through `crate::io` (temporary file, then rename).
//! This layer sits above the fitting engine (packs re-prove `Q > 0` with
//! [`crate::fit::poles`]) and below reports and the command line.
//! A new model encoding goes into `ratbrdf_eval::format` (the renderer side
//! must read it) and gets a [`models::ModelFormat`] variant here.

pub mod alta_function;
pub mod models;
pub mod scene;
pub mod shader;
pub mod view;
