//! The in-memory sample set every reader produces and every fit consumes.

use ratbrdf_eval::Parametrization;
use std::path::PathBuf;

/// Measured samples: inputs in a parametrization, one or more output channels,
/// optionally explicit intervals.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// Where the samples came from (file path or a description).
    pub source: PathBuf,
    /// Parametrization of the input columns.
    pub param: Parametrization,
    /// Number of output channels.
    pub nout: usize,
    /// Inputs, row-major `samples x param.dim()`.
    pub x: Vec<f64>,
    /// Outputs, row-major `samples x nout`.
    pub y: Vec<f64>,
    /// Explicit intervals `[lo, hi]` per sample and channel (from `#VS 1|2`),
    /// row-major `samples x nout`.
    pub bounds: Option<Vec<[f64; 2]>>,
    /// 1-based source line of each sample (0 when not read from a file).
    pub lines: Vec<usize>,
    /// `#PARAM_OUT` value, if any.
    pub param_out: Option<String>,
    /// Other header lines, verbatim without the `#`.
    pub meta: Vec<String>,
}

impl Dataset {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.lines.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }

    /// Input dimension.
    pub fn nin(&self) -> usize {
        self.param.dim()
    }

    /// Inputs of sample `i`.
    pub fn xi(&self, i: usize) -> &[f64] {
        let d = self.nin();
        &self.x[i * d..(i + 1) * d]
    }

    /// Output `c` of sample `i`.
    pub fn yi(&self, i: usize, c: usize) -> f64 {
        self.y[i * self.nout + c]
    }

    /// Keeps the samples whose index satisfies `keep`.
    pub fn filter(&self, keep: impl Fn(usize) -> bool) -> Dataset {
        let mut out = Dataset {
            x: vec![],
            y: vec![],
            bounds: self.bounds.as_ref().map(|_| vec![]),
            lines: vec![],
            ..self.clone()
        };
        for i in 0..self.len() {
            if keep(i) {
                out.x.extend_from_slice(self.xi(i));
                out.y.extend_from_slice(&self.y[i * self.nout..(i + 1) * self.nout]);
                if let (Some(b), Some(ob)) = (&self.bounds, out.bounds.as_mut()) {
                    ob.extend_from_slice(&b[i * self.nout..(i + 1) * self.nout]);
                }
                out.lines.push(self.lines[i]);
            }
        }
        out
    }

    /// Name of output channel `c`: `r`, `g`, `b` for three channels, else
    /// the index as text. Models and reports label channels with it.
    pub fn channel_name(&self, c: usize) -> String {
        if self.nout == 3 {
            ["r", "g", "b"][c.min(2)].to_string()
        } else {
            c.to_string()
        }
    }

    /// The same samples with only output channel `c` (`c < nout`), as
    /// `ratbrdf batch` fits one channel per job.
    pub fn channel(&self, c: usize) -> Dataset {
        self.channels(&[c])
    }

    /// The same samples with only the output channels `list` (each
    /// `< nout`), in that order, as `eval` checks a pack's material on the
    /// channels the pack kept.
    pub fn channels(&self, list: &[usize]) -> Dataset {
        let n = self.nout;
        let pick = |v: &[f64]| -> Vec<f64> { v.chunks(n).flat_map(|row| list.iter().map(|&c| row[c])).collect() };
        Dataset {
            source: self.source.clone(),
            param: self.param,
            nout: list.len(),
            x: self.x.clone(),
            y: pick(&self.y),
            bounds: self.bounds.as_ref().map(|b| b.chunks(n).flat_map(|row| list.iter().map(|&c| row[c])).collect()),
            lines: self.lines.clone(),
            param_out: self.param_out.clone(),
            meta: self.meta.clone(),
        }
    }

    /// The same samples expressed in another parametrization (3-D maps only
    /// between each other; Cartesian is 6-D).
    /// An error naming the file when its samples are raw coordinates, for
    /// the jobs that need directions (`what` says which).
    pub fn require_directions(&self, what: &str) -> crate::error::Result<()> {
        if self.param.is_raw() {
            return Err(crate::error::Error::Data {
                path: self.source.clone(),
                msg: format!(
                    "the samples are raw coordinates (#PARAM_IN UNKNOWN), with no directions behind them: {what} \
                     needs a direction parametrization (name it with --input-param if the file has one)"
                ),
            });
        }
        Ok(())
    }

    /// The samples in another parametrization (through directions). Raw
    /// coordinates convert only to themselves; check with
    /// [`Dataset::require_directions`] first (otherwise NaN coordinates).
    pub fn to_param(&self, to: Parametrization) -> Dataset {
        if to == self.param {
            return self.clone();
        }
        let dt = to.dim();
        let mut x = vec![0.0; self.len() * dt];
        for i in 0..self.len() {
            self.param.convert(to, self.xi(i), &mut x[i * dt..(i + 1) * dt]);
        }
        Dataset { param: to, x, ..self.clone() }
    }
}
