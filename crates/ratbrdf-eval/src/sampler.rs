//! Importance sampling of fitted models: a renderer's BSDF sampler.
//!
//! A [`Sampler`] draws view directions `wo` for a light direction `wi` with
//! a density close to the reflected-radiance integrand `f_r(wi, wo)
//! cos(theta_o)` of one channel of a [`Model`], and gives the density and the
//! Monte Carlo weight `f_r cos(theta_o) / pdf` of each draw. It is
//! deterministic (the same inputs give the same bits), needs no solver, and
//! never panics: directions below the surface or non-finite inputs give
//! `None` / a density of 0.
//!
//! # The density
//! Directions are in the local shading frame of the crate (normal `+z`,
//! `wi` towards the light, `wo` towards the viewer, both away from the
//! surface; see [`crate::param`]). The models are isotropic, so the sampler
//! tabulates light directions in the `x-z` plane only (azimuth 0) and
//! rotates every query about `z` into that frame and back.
//!
//! * **Incidence bins.** `theta_i` in `[0, pi/2)` is cut into `Ni` equal
//!   bins ([`SamplerSettings::theta_i_bins`]); bin `k` is tabulated at its
//!   centre `theta_k = (k + 1/2) pi / (2 Ni)`, with the light
//!   `(sin theta_k, 0, cos theta_k)`. A query uses the bin that contains its
//!   `theta_i`, i.e. the nearest centre (no interpolation between bins: the
//!   density is then exactly one bin's table, which keeps [`Sampler::pdf`]
//!   and [`Sampler::sample`] trivially consistent; the weight corrects for
//!   the difference between `theta_i` and the bin centre).
//! * **Cells.** The upper hemisphere of `wo` is cut into `No` rows of equal
//!   `theta_o` width ([`SamplerSettings::theta_o_bins`]) and `Nphi` columns of
//!   equal azimuth width `dphi = 2 pi / Nphi`
//!   ([`SamplerSettings::phi_o_bins`]). Columns are centred on azimuth 0
//!   (column `c` covers `phi` in `[(c - 1/2) dphi, (c + 1/2) dphi)`), so the
//!   plane of incidence, where retro and mirror lobes peak, runs through
//!   cell centres. Cell `(r, c)` spans `cos theta` in `[z_{r+1}, z_r)` with
//!   `z_r = cos(r pi / (2 No))` (`z_0 = 1` and `z_No = 0` exactly) and has
//!   solid angle `dOmega_rc = (z_r - z_{r+1}) dphi`.
//! * **Cell masses.** `g_rc = max(f_r(wi_k, w_rc) cos(theta_rc), 0)`, evaluated
//!   by the model's [`Evaluator`] at the cell centre `w_rc` (the `theta`
//!   midpoint and the column's centre azimuth) on the configured channel; a
//!   non-finite value counts as 0. The cell's probability mass is
//!   `g_rc dOmega_rc / M` with `M = sum g_rc dOmega_rc`.
//! * **CDFs.** A marginal CDF over the rows (`R_r`, the mass of rows
//!   `0..r`) and, per row, a conditional CDF over its columns (`C_rc`, the
//!   share of columns `0..=c` in the row's mass). The density is read back
//!   *from these stored CDFs*, not from the masses: the table density of a
//!   direction in cell `(r, c)` is
//!
//!   `p_table = (R_{r+1} - R_r) (C_rc - C_r(c-1)) / dOmega_rc`,
//!
//!   which is exactly the probability with which the sampling below lands in
//!   the cell divided by its solid angle, so the density a renderer gets
//!   from [`Sampler::pdf`] is the one the draws follow (rounding aside).
//! * **Mixture.** A share [`COSINE_MIX`] of the draws comes from the cosine
//!   hemisphere density `cos(theta_o) / pi`:
//!
//!   `pdf = a cos(theta_o) / pi + (1 - a) p_table`, `a = COSINE_MIX`.
//!
//!   The density is then positive wherever `cos(theta_o) > 0`, so wherever
//!   `f_r` may be nonzero (the estimator stays unbiased even where the table
//!   missed a lobe between cell centres, with weight at most
//!   `pi f_r / COSINE_MIX`). An incidence bin whose masses are all 0 (a fit
//!   that is 0 or negative at that incidence) or whose total is not finite
//!   uses `a = 1`: it samples the cosine distribution.
//!
//! # The mapping
//! [`Sampler::sample`] takes two uniform numbers `u1, u2` in `[0, 1)`:
//! `u1 < a` selects the cosine part, sampled (Malley's method) from
//! `u1 / a` and `u2`: `cos(theta_o) = sqrt(1 - u1 / a)`, `phi = 2 pi u2`.
//! Otherwise `u' = (u1 - a) / (1 - a)` selects the row `r` with
//! `R_r <= u' < R_{r+1}`, and its position in that interval,
//! `t = (u' - R_r) / (R_{r+1} - R_r)`, gives `cos(theta_o) = z_{r+1} + t (z_r -
//! z_{r+1})`; `u2` selects the column the same way in the row's conditional
//! CDF, and its position in the column's interval the azimuth. Both are
//! uniform inside the cell in `(cos theta, phi)`, so the density is constant
//! per solid angle within each cell, as `p_table` says. The direction is
//! then rotated back to the light's azimuth. The returned `pdf` is
//! [`Sampler::pdf`] evaluated on the returned direction, so the two are
//! equal bit for bit.
//!
//! # Cost of the default settings
//! Memory: the conditional CDFs are `f32`, [`BYTES_PER_CELL`] (4) bytes per
//! cell, plus 8 bytes per row of each incidence bin (the marginal CDFs, `f64`,
//! `theta_o_bins + 1` per bin), per row boundary and per incidence bin; the
//! default `32 x 64 x 128` table (262,144 cells) takes 1,065,992 bytes
//! (1.02 MiB, [`Sampler::table_bytes`]), besides the model's [`Evaluator`].
//! Building it evaluates the model once per cell, in batches
//! ([`Evaluator::eval_cos_batch`]). Measured on `data/reference-model.json`
//! (a 48-coefficient fit) in release mode on the 2-core development machine
//! (AMD EPYC, shared with other builds at the time, so these are upper
//! figures): 25 ms for the default table (best of 7 builds), 1.7 s and
//! 64.3 MiB for a table of [`MAX_CELLS`] cells (`64 x 512 x 512`). A
//! [`Sampler::sample`] call took 0.75 us there, the model evaluation for the
//! weight included.
//!
//! # Example
//! ```
//! use ratbrdf_eval::{Sampler, SamplerSettings};
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference-model.json");
//! let model = ratbrdf_eval::load(path).unwrap();
//! let sampler = Sampler::new(&model, &SamplerSettings::default()).unwrap();
//! let wi = [0.5f64.sin(), 0.0, 0.5f64.cos()];
//! let s = sampler.sample(wi, 0.3, 0.7).expect("the light is above the surface");
//! assert!(s.wo[2] > 0.0);
//! assert_eq!(sampler.pdf(wi, s.wo), s.pdf);
//! assert_eq!(s.weight, model.evaluator().eval_cos(0, wi, s.wo) / s.pdf);
//! // Below the surface: no sample, density 0.
//! assert!(sampler.sample([0.0, 0.0, -1.0], 0.3, 0.7).is_none());
//! assert_eq!(sampler.pdf(wi, [0.0, 0.0, -1.0]), 0.0);
//! ```

use crate::math::{atan2, normalize};
use crate::model::{Evaluator, Model};
use std::f64::consts::{FRAC_1_PI, FRAC_PI_2, PI};

/// Share of the draws taken from the cosine hemisphere density
/// `cos(theta_o) / pi`. 5 %: enough that the density is positive wherever
/// `cos(theta_o) > 0` and the weight stays below `pi f_r / 0.05` where the
/// table underestimates a lobe, while 95 % of the draws follow the table.
/// (pbrt and Mitsuba mix a comparable share of a simple density into
/// tabulated BSDF samplers for the same reason.)
pub const COSINE_MIX: f64 = 0.05;

/// Largest number of bins along one axis of the table.
pub const MAX_BINS: usize = 4096;

/// Largest number of table cells (`theta_i_bins * theta_o_bins *
/// phi_o_bins`): 2^24, i.e. 64 MiB of conditional CDFs and under 2 s of
/// evaluations to build (see the module docs).
pub const MAX_CELLS: u64 = 1 << 24;

/// Bytes of table per cell: one `f32` entry of a conditional CDF.
pub const BYTES_PER_CELL: usize = std::mem::size_of::<f32>();

/// The largest `f64` below 1: where remapped uniform numbers are clamped so
/// that they stay in `[0, 1)` despite rounding.
const BELOW_ONE: f64 = 1.0 - f64::EPSILON / 2.0;

/// Resolution and channel of a [`Sampler`]'s table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SamplerSettings {
    /// Number of incidence bins over `theta_i` in `[0, pi/2)`. Default 32
    /// (2.8 degrees per bin).
    pub theta_i_bins: usize,
    /// Number of rows over `theta_o` in `[0, pi/2]`. Default 64 (1.4 degrees
    /// per row).
    pub theta_o_bins: usize,
    /// Number of columns over the azimuth `phi_o` in `[0, 2 pi)`. Default
    /// 128 (2.8 degrees per column).
    pub phi_o_bins: usize,
    /// The model channel whose `f_r cos(theta_o)` is sampled and weighted.
    /// Default 0 (the only channel of a monochrome fit).
    pub channel: usize,
}

impl Default for SamplerSettings {
    fn default() -> Self {
        SamplerSettings { theta_i_bins: 32, theta_o_bins: 64, phi_o_bins: 128, channel: 0 }
    }
}

impl SamplerSettings {
    /// Number of table cells, `theta_i_bins * theta_o_bins * phi_o_bins`
    /// (saturating).
    pub fn cells(&self) -> u64 {
        [self.theta_i_bins, self.theta_o_bins, self.phi_o_bins]
            .iter()
            .fold(1u64, |acc, &n| acc.saturating_mul(n as u64))
    }

    /// Checks the settings against a model: every bin count in
    /// `1..=`[`MAX_BINS`], at most [`MAX_CELLS`] cells, and `channel` a
    /// channel of `model`.
    pub fn validate(&self, model: &Model) -> Result<(), SamplerError> {
        for (name, value) in
            [("theta_i_bins", self.theta_i_bins), ("theta_o_bins", self.theta_o_bins), ("phi_o_bins", self.phi_o_bins)]
        {
            if !(1..=MAX_BINS).contains(&value) {
                return Err(SamplerError::Bins { name, value });
            }
        }
        let cells = self.cells();
        if cells > MAX_CELLS {
            return Err(SamplerError::TooLarge { cells });
        }
        if self.channel >= model.channels.len() {
            return Err(SamplerError::Channel { channel: self.channel, count: model.channels.len() });
        }
        Ok(())
    }
}

/// Why a [`Sampler`] could not be built.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SamplerError {
    /// A bin count outside `1..=`[`MAX_BINS`].
    #[error("{name} = {value}: must be in 1..={MAX_BINS}")]
    Bins {
        /// Setting name.
        name: &'static str,
        /// Its value.
        value: usize,
    },
    /// More than [`MAX_CELLS`] cells.
    #[error("{cells} table cells exceed the limit of {MAX_CELLS}")]
    TooLarge {
        /// Requested number of cells.
        cells: u64,
    },
    /// The channel is not one of the model's.
    #[error("channel {channel} does not exist (the model has {count})")]
    Channel {
        /// Requested channel.
        channel: usize,
        /// The model's channel count.
        count: usize,
    },
    /// A raw-coordinate model has no directions to sample.
    #[error("the model has raw coordinates, not directions: nothing to sample")]
    NoDirections,
    /// The model fails [`Model::check`].
    #[error("invalid model: {0}")]
    Model(String),
}

/// One drawn direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// View direction: a unit vector with `z > 0` (local frame).
    pub wo: [f64; 3],
    /// Density of `wo` per unit solid angle, `> 0`; equal to
    /// [`Sampler::pdf`]`(wi, wo)`.
    pub pdf: f64,
    /// Monte Carlo weight `f_r(wi, wo) cos(theta_o) / pdf` of the configured
    /// channel ([`Evaluator::eval_cos`] divided by `pdf`). Negative where
    /// the fit is negative: the sampler does not clamp the model's values.
    pub weight: f64,
}

/// Importance sampler of one channel of a model (see the module docs).
///
/// Holds the model's [`Evaluator`] (for the weights) and the tables; `Send +
/// Sync`, so one sampler serves every render thread.
#[derive(Clone)]
pub struct Sampler<'a> {
    eval: Evaluator<'a>,
    settings: SamplerSettings,
    /// `pi / 2 / theta_i_bins`.
    d_theta_i: f64,
    /// `2 pi / phi_o_bins`.
    d_phi: f64,
    /// `z_r = cos(theta)` at the row boundaries, `theta_o_bins + 1` values,
    /// decreasing from exactly 1 to exactly 0.
    cos_bounds: Vec<f64>,
    /// Per incidence bin: the share `a` of the cosine density
    /// ([`COSINE_MIX`], or 1 for a bin without table mass).
    mix: Vec<f64>,
    /// Per incidence bin, `theta_o_bins + 1` values: the marginal CDF over
    /// rows, from exactly 0 to exactly 1.
    row_cdf: Vec<f64>,
    /// Per incidence bin and row, `phi_o_bins` values: the conditional CDF
    /// at the end of each column (the start, 0, is implicit; the last is 1).
    col_cdf: Vec<f32>,
}

impl std::fmt::Debug for Sampler<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sampler")
            .field("settings", &self.settings)
            .field("table_bytes", &self.table_bytes())
            .field("cosine_only_bins", &self.mix.iter().filter(|&&a| a == 1.0).count())
            .finish_non_exhaustive()
    }
}

/// A light direction reduced to what the tables need.
#[derive(Clone, Copy, Debug)]
struct Frame {
    /// `cos` and `sin` of the light's azimuth (1, 0 when it has none).
    cos: f64,
    sin: f64,
    /// Incidence bin.
    bin: usize,
}

impl Frame {
    /// From the frame where the light has azimuth 0 to the local frame.
    #[inline]
    fn to_world(self, v: [f64; 3]) -> [f64; 3] {
        [self.cos * v[0] - self.sin * v[1], self.sin * v[0] + self.cos * v[1], v[2]]
    }

    /// From the local frame to the frame where the light has azimuth 0.
    #[inline]
    fn to_canonical(self, v: [f64; 3]) -> [f64; 3] {
        [self.cos * v[0] + self.sin * v[1], -self.sin * v[0] + self.cos * v[1], v[2]]
    }
}

/// `sqrt(x^2 + y^2)` of unit-vector components, `hypot` where the squares
/// could underflow.
#[inline]
fn planar_len(x: f64, y: f64) -> f64 {
    let s2 = x * x + y * y;
    if s2 > 1e-290 {
        s2.sqrt()
    } else {
        x.hypot(y)
    }
}

/// `x` clamped to `[0, 1)`.
#[inline]
fn unit_interval(x: f64) -> f64 {
    x.clamp(0.0, BELOW_ONE)
}

/// A unit direction from `cos(theta)` and an azimuth.
#[inline]
fn direction(z: f64, phi: f64) -> [f64; 3] {
    let s = ((1.0 - z) * (1.0 + z)).max(0.0).sqrt();
    [s * phi.cos(), s * phi.sin(), z]
}

impl<'a> Sampler<'a> {
    /// Builds the tables of channel `settings.channel` of `model` (see the
    /// module docs for the density; the cost is one model evaluation per
    /// cell). Fails if the settings are invalid ([`SamplerSettings::validate`]),
    /// the model fails [`Model::check`], or it has raw coordinates.
    pub fn new(model: &'a Model, settings: &SamplerSettings) -> Result<Sampler<'a>, SamplerError> {
        model.check().map_err(SamplerError::Model)?;
        if model.parametrization.is_raw() {
            return Err(SamplerError::NoDirections);
        }
        settings.validate(model)?;
        let (ni, no, np) = (settings.theta_i_bins, settings.theta_o_bins, settings.phi_o_bins);
        let d_theta_i = FRAC_PI_2 / ni as f64;
        let d_theta_o = FRAC_PI_2 / no as f64;
        let d_phi = 2.0 * PI / np as f64;
        let mut cos_bounds: Vec<f64> = (0..=no).map(|r| (r as f64 * d_theta_o).cos()).collect();
        cos_bounds[0] = 1.0;
        cos_bounds[no] = 0.0;
        // Cell centres: theta midpoints, column centre azimuths.
        let rows: Vec<(f64, f64)> = (0..no).map(|r| ((r as f64 + 0.5) * d_theta_o).sin_cos()).collect();
        let cols: Vec<(f64, f64)> = (0..np).map(|c| (c as f64 * d_phi).sin_cos()).collect();
        let eval = model.evaluator();
        let ch = settings.channel;

        let mut mix = vec![1.0; ni];
        let mut row_cdf = vec![0.0; ni * (no + 1)];
        let mut col_cdf = vec![0f32; ni * no * np];
        let mut wi_row = vec![[0.0; 3]; np];
        let mut wo_row = vec![[0.0; 3]; np];
        let mut g = vec![0.0; np];
        let mut row_mass = vec![0.0; no];
        for k in 0..ni {
            let (s, c) = ((k as f64 + 0.5) * d_theta_i).sin_cos();
            wi_row.fill([s, 0.0, c]);
            let cdf = &mut col_cdf[k * no * np..(k + 1) * no * np];
            for (r, &(st, ct)) in rows.iter().enumerate() {
                for (w, &(sp, cp)) in wo_row.iter_mut().zip(&cols) {
                    *w = [st * cp, st * sp, ct];
                }
                eval.eval_cos_batch(ch, &wi_row, &wo_row, &mut g);
                let mut sum = 0.0;
                let out = &mut cdf[r * np..(r + 1) * np];
                for (o, &v) in out.iter_mut().zip(&g) {
                    // `v > 0` is false for NaN: NaN and negative values count as 0.
                    if v > 0.0 && v.is_finite() {
                        sum += v;
                    }
                    *o = sum as f32;
                }
                if sum > 0.0 && sum.is_finite() {
                    for o in out.iter_mut() {
                        *o = (*o as f64 / sum).min(1.0) as f32;
                    }
                    row_mass[r] = sum * (cos_bounds[r] - cos_bounds[r + 1]) * d_phi;
                } else {
                    // Never sampled (row probability 0); a uniform CDF keeps the row well formed.
                    for (c, o) in out.iter_mut().enumerate() {
                        *o = ((c + 1) as f64 / np as f64) as f32;
                    }
                    row_mass[r] = 0.0;
                }
                out[np - 1] = 1.0;
            }
            let total: f64 = row_mass.iter().sum();
            let rc = &mut row_cdf[k * (no + 1)..(k + 1) * (no + 1)];
            if total > 0.0 && total.is_finite() {
                mix[k] = COSINE_MIX;
                let mut acc = 0.0;
                for r in 0..no {
                    acc += row_mass[r];
                    rc[r + 1] = (acc / total).min(1.0);
                }
            } else {
                for r in 0..no {
                    rc[r + 1] = (r + 1) as f64 / no as f64;
                }
            }
            rc[0] = 0.0;
            rc[no] = 1.0;
        }
        Ok(Sampler { eval, settings: *settings, d_theta_i, d_phi, cos_bounds, mix, row_cdf, col_cdf })
    }

    /// The settings the tables were built with.
    pub fn settings(&self) -> &SamplerSettings {
        &self.settings
    }

    /// Bytes held by the tables (not counting the model's evaluator):
    /// [`BYTES_PER_CELL`] per cell, 8 per row of each incidence bin and per
    /// row boundary, 8 per incidence bin.
    pub fn table_bytes(&self) -> usize {
        self.col_cdf.len() * BYTES_PER_CELL
            + (self.row_cdf.len() + self.cos_bounds.len() + self.mix.len()) * std::mem::size_of::<f64>()
    }

    /// Incidence bins whose table is empty (the fit is nowhere positive at
    /// the bin's centre incidence): their queries sample the cosine density.
    pub fn cosine_only_bins(&self) -> usize {
        self.mix.iter().filter(|&&a| a == 1.0).count()
    }

    /// The light direction's azimuth and incidence bin; `None` for a zero,
    /// non-finite or below-surface (`z <= 0` once normalised) direction.
    #[inline]
    fn frame(&self, wi: [f64; 3]) -> Option<Frame> {
        let w = normalize(wi)?;
        if !(w[2] > 0.0) {
            return None;
        }
        let s = planar_len(w[0], w[1]);
        let (cos, sin) = if s > 0.0 { (w[0] / s, w[1] / s) } else { (1.0, 0.0) };
        let theta = atan2(s, w[2]);
        // `as usize` saturates (and sends NaN to 0); `theta < pi/2` here anyway.
        let bin = ((theta / self.d_theta_i) as usize).min(self.settings.theta_i_bins - 1);
        Some(Frame { cos, sin, bin })
    }

    /// Row of `cos(theta) = z`: the `r` with `z_{r+1} <= z < z_r` (row 0
    /// includes `z = 1`).
    #[inline]
    fn row_of(&self, z: f64) -> usize {
        self.cos_bounds[1..self.settings.theta_o_bins].partition_point(|&b| b > z)
    }

    /// Column of the azimuth of `(x, y)`.
    #[inline]
    fn col_of(&self, x: f64, y: f64) -> usize {
        let np = self.settings.phi_o_bins as i64;
        let c = (atan2(y, x) / self.d_phi + 0.5).floor() as i64;
        c.rem_euclid(np) as usize
    }

    /// Density at a unit `v` in the bin's canonical frame.
    #[inline]
    fn pdf_canonical(&self, bin: usize, v: [f64; 3]) -> f64 {
        if !(v[2] > 0.0) {
            return 0.0;
        }
        let a = self.mix[bin];
        let cosine = v[2] * FRAC_1_PI;
        if a == 1.0 {
            return cosine;
        }
        let (no, np) = (self.settings.theta_o_bins, self.settings.phi_o_bins);
        let r = self.row_of(v[2]);
        let c = self.col_of(v[0], v[1]);
        let rc = &self.row_cdf[bin * (no + 1)..(bin + 1) * (no + 1)];
        let cc = &self.col_cdf[(bin * no + r) * np..(bin * no + r + 1) * np];
        let p_row = rc[r + 1] - rc[r];
        let p_col = cc[c] as f64 - if c == 0 { 0.0 } else { cc[c - 1] as f64 };
        let solid_angle = (self.cos_bounds[r] - self.cos_bounds[r + 1]) * self.d_phi;
        a * cosine + (1.0 - a) * (p_row * p_col / solid_angle)
    }

    /// A direction of the bin's table from `u1, u2` in `[0, 1)`, in the
    /// canonical frame.
    fn sample_table(&self, bin: usize, u1: f64, u2: f64) -> [f64; 3] {
        let (no, np) = (self.settings.theta_o_bins, self.settings.phi_o_bins);
        let rc = &self.row_cdf[bin * (no + 1)..(bin + 1) * (no + 1)];
        // R_r <= u1 < R_{r+1}: R_0 = 0 <= u1 and R_no = 1 > u1.
        let r = rc[1..].partition_point(|&x| x <= u1).min(no - 1);
        let t = unit_interval((u1 - rc[r]) / (rc[r + 1] - rc[r]));
        let (hi, lo) = (self.cos_bounds[r], self.cos_bounds[r + 1]);
        let mut z = lo + t * (hi - lo);
        if r > 0 && z >= hi {
            // Rounding reached the row above: the largest value below `hi` (> 0).
            z = f64::from_bits(hi.to_bits() - 1);
        }
        let cc = &self.col_cdf[(bin * no + r) * np..(bin * no + r + 1) * np];
        let c = cc.partition_point(|&x| x as f64 <= u2).min(np - 1);
        let lo_c = if c == 0 { 0.0 } else { cc[c - 1] as f64 };
        let t = unit_interval((u2 - lo_c) / (cc[c] as f64 - lo_c));
        direction(z, (c as f64 - 0.5 + t) * self.d_phi)
    }

    /// Density per unit solid angle with which [`Sampler::sample`] draws
    /// `wo` for the light `wi` (both normalised here; any length). 0 when
    /// either is zero, non-finite or below the surface.
    pub fn pdf(&self, wi: [f64; 3], wo: [f64; 3]) -> f64 {
        let (Some(f), Some(v)) = (self.frame(wi), normalize(wo)) else {
            return 0.0;
        };
        self.pdf_canonical(f.bin, f.to_canonical(v))
    }

    /// Draws a view direction for the light `wi` (any length) from the
    /// uniform numbers `u1, u2` in `[0, 1)`. `None` when `wi` is zero,
    /// non-finite or below the surface, when `u1` or `u2` is outside
    /// `[0, 1)` (or NaN), and in the rare draws that land exactly on the
    /// horizon (density 0; probability of the order of 2^-53).
    pub fn sample(&self, wi: [f64; 3], u1: f64, u2: f64) -> Option<Sample> {
        if !((0.0..1.0).contains(&u1) && (0.0..1.0).contains(&u2)) {
            return None;
        }
        let f = self.frame(wi)?;
        let a = self.mix[f.bin];
        let v = if u1 < a {
            // Cosine hemisphere (Malley): r^2 = u, cos(theta) = sqrt(1 - u).
            let u = unit_interval(u1 / a);
            direction((1.0 - u).sqrt(), 2.0 * PI * u2)
        } else {
            self.sample_table(f.bin, unit_interval((u1 - a) / (1.0 - a)), u2)
        };
        let wo = f.to_world(v);
        let pdf = self.pdf(wi, wo);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        let weight = self.eval.eval_cos(self.settings.channel, wi, wo) / pdf;
        Some(Sample { wo, pdf, weight })
    }

    /// `f_r(wi, wo) cos(theta_o)` of the sampled channel (the integrand the
    /// table follows; [`Evaluator::eval_cos`]).
    pub fn eval_cos(&self, wi: [f64; 3], wo: [f64; 3]) -> f64 {
        self.eval.eval_cos(self.settings.channel, wi, wo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampler_is_send_sync() {
        fn f<T: Send + Sync>() {}
        f::<Sampler<'static>>();
    }

    #[test]
    fn rows_and_columns_invert_the_sampling_map() {
        let m = crate::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference-model.json")).unwrap();
        let s =
            Sampler::new(&m, &SamplerSettings { theta_i_bins: 4, theta_o_bins: 7, phi_o_bins: 9, channel: 0 }).unwrap();
        for r in 0..7 {
            for t in [0.0, 0.5, BELOW_ONE] {
                let z = s.cos_bounds[r + 1] + t * (s.cos_bounds[r] - s.cos_bounds[r + 1]);
                let z = if r > 0 && z >= s.cos_bounds[r] { f64::from_bits(s.cos_bounds[r].to_bits() - 1) } else { z };
                if z > 0.0 {
                    assert_eq!(s.row_of(z), r, "z = {z}");
                }
            }
        }
        for c in 0..9 {
            let phi = c as f64 * s.d_phi;
            assert_eq!(s.col_of(phi.cos(), phi.sin()), c);
        }
    }
}
