//! Command-line spellings of the library's enums, shared by the verbs.
//! (The library's enums carry no clap derive, so the lean crate stays free
//! of clap.)

use clap::ValueEnum;
use ratbrdf::{Basis, Parametrization, Prefactor};

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
/// `--param` values.
pub enum ParamArg {
    Back,
    LightView,
    Native,
    Rusinkiewicz,
    /// The data file's raw coordinates (`#PARAM_IN UNKNOWN`), their count from the file.
    Raw,
}

impl From<ParamArg> for Parametrization {
    fn from(p: ParamArg) -> Self {
        match p {
            ParamArg::Back => Parametrization::Back,
            ParamArg::LightView => Parametrization::LightView,
            ParamArg::Native => Parametrization::Native,
            ParamArg::Rusinkiewicz => Parametrization::Rusinkiewicz,
            // The dimension is the data's: `fit` fills it in (`Raw(0)` is refused otherwise).
            ParamArg::Raw => Parametrization::Raw(0),
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
/// `--basis` values.
pub enum BasisArg {
    Chebyshev,
    Legendre,
    Monomial,
}

impl From<BasisArg> for Basis {
    fn from(b: BasisArg) -> Self {
        match b {
            BasisArg::Chebyshev => Basis::Chebyshev,
            BasisArg::Legendre => Basis::Legendre,
            BasisArg::Monomial => Basis::Monomial,
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
/// `--prefactor` values.
pub enum PrefactorArg {
    None,
    CosV,
    CosLCosV,
}

impl From<PrefactorArg> for Prefactor {
    fn from(p: PrefactorArg) -> Self {
        match p {
            PrefactorArg::None => Prefactor::None,
            PrefactorArg::CosV => Prefactor::CosV,
            PrefactorArg::CosLCosV => Prefactor::CosLCosV,
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
/// `--objective` values.
pub enum ObjectiveArg {
    MaxMargin,
    MinNorm,
    L2,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
/// `--terms` values.
pub enum TermsArg {
    /// The term families of `--term-weights`, `--even`, `--q-weights`, `--q-even`.
    Given,
    /// A search over several families ([`ratbrdf::TermPair::auto_candidates`]).
    Auto,
    /// Terms chosen by reweighted L1 over a dictionary of every term up to
    /// `--sparse-degree` ([`ratbrdf::SparseTerms`]).
    Sparse,
}
