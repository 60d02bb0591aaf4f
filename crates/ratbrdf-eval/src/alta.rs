//! ALTA's rational function files (`.brdf`, `.func`) read as models, and the
//! conventions that ratbrdf's ALTA writer (`ratbrdf::output::alta_function`)
//! shares with this reader: the function classes ([`AltaPlugin`]), ALTA's
//! term order ([`alta_term_order`]) and how ALTA's coordinates relate to ours
//! ([`AltaFrame`], [`axis_map`]).
//!
//! # What is read
//! [`format::decode`](crate::format::decode) (hence [`load`](crate::load),
//! the C API and Python) hands a file whose first line is exactly
//! `#ALTA FUNC HEADER` to [`parse`] with the default [`ReadOptions`]. The
//! layout is the one ALTA's plugin manager and `rational_function::load`
//! read:
//!
//! * A header up to `#ALTA HEADER END` (or, as in ALTA, up to the first line
//!   that does not start with `#`): `#DIM nX nY` (required), `#PARAM_IN`
//!   (default `UNKNOWN_INPUT`), `#PARAM_OUT`, and `#CMD`, whose `--func`
//!   option picks the class (none: ALTA's core monomial `rational_function`).
//!   Lines that start with `# ` are comments; the two comments ratbrdf's
//!   writer adds (`# ratbrdf: channels ...` and `... ALTA coordinates as
//!   computed from ...`) give the channel names and the frame back.
//! * `#FUNC rational_function`, `#MIN` and `#MAX` with `nX` numbers each, and
//!   per output channel `#NP n`, `#NQ m` and `n + m` lines of `nX` degrees
//!   and one coefficient. As in ALTA the `i`-th coefficient multiplies the
//!   `i`-th term of ALTA's order; the degree columns are checked to be
//!   integers (a row's width), not used.
//!
//! The classes: `rational_function` (monomials), `rational_function_chebychev`,
//! `rational_function_legendre`, and `rational_function_cosine` (Legendre,
//! each numerator term times `cos(theta_l) cos(theta_v)`: ratbrdf's
//! `cos-l-cos-v` prefactor; ALTA applies no factor to `UNKNOWN_INPUT`
//! coordinates, so such a file is a plain Legendre function).
//!
//! As ALTA does when it loads a file, both polynomials of a channel are
//! divided by `Q`'s constant coefficient when its magnitude exceeds `1e-16`:
//! `P / Q` is unchanged and `Q` is ALTA's, so a positivity check of the
//! model's `Q` is one of ALTA's function. Zero coefficients are dropped (the
//! constant terms are kept).
//!
//! # Parametrizations
//! `ISOTROPIC_TL_TV_PROJ_DPHI`, `SCHLICK_TL_TK_PROJ_DPHI`,
//! `RETRO_TL_TVL_PROJ_DPHI` and `CARTESIAN` become ours by the sign and axis
//! map of [`axis_map`] (its inverse: a coefficient of an ALTA term takes the
//! sign `(-1)^d` for each mirrored axis of degree `d`, and a mirrored axis'
//! box `[-max, -min]`). `UNKNOWN_INPUT` becomes [`Parametrization::Raw`] of
//! `nX` inputs. `RUSIN_TH_TD_PD` is refused (ALTA's `phi_d` is half a turn
//! from ours, which no change of coefficients undoes). ALTA's other
//! parametrizations (`STARK_2D`, `RUSIN_TH_TD`, ...) have no map in this
//! crate: refused by default, or, with [`ReadOptions::raw_coords`], read as a
//! raw function of their `nX` coordinates (evaluate it at coordinates; the
//! direction calls return NaN).
//!
//! # Clamping
//! ALTA maps `x` to `u = 2 ((x - min) / (max - min) - 1/2)` without
//! clamping, so outside `[#MIN, #MAX]` it extrapolates the polynomials;
//! ratbrdf clamps `u` to `[-1, 1]`, i.e. it evaluates the nearest point of
//! the box. Inside the box the two agree.
//!
//! # Bad input
//! Every problem is a [`FormatError::Alta`] (malformed: truncated file,
//! `#NP` larger than the rows, rows of the wrong width, a `#DIM` that
//! disagrees with the parametrization, counts the file cannot hold) or
//! [`FormatError::AltaUnsupported`] (well formed, but no ratbrdf model
//! expresses it: nonlinear classes, parametrizations without a map), both
//! with the 1-based line. No count read from the file allocates before it is
//! checked against the number of lines that follow.

use crate::basis::{Basis, MAX_DEGREE, MAX_DIM};
use crate::format::FormatError;
use crate::model::{Channel, ChannelStats, DomainMap, Model, OutputUnit, Poly, Prefactor, MAX_CHANNELS, MAX_TERMS};
use crate::param::Parametrization;

/// The exact first line of an ALTA function file.
pub const HEADER: &str = "#ALTA FUNC HEADER";

/// ALTA divides a channel's coefficients by `Q`'s constant coefficient when
/// its magnitude exceeds this (`rational_function_1d::update`).
pub const ALTA_NORMALIZE_MIN: f64 = 1.0e-16;

/// True when `bytes` open with [`HEADER`] (what [`crate::format::decode`]
/// checks to hand a file to [`parse`]).
pub fn is_alta_function(bytes: &[u8]) -> bool {
    bytes.starts_with(HEADER.as_bytes())
}

/// Where ALTA takes a function's coordinates from when it evaluates it
/// (see [`axis_map`] for the sign each choice implies).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum AltaFrame {
    /// ALTA converts from data files in native coordinates
    /// (`ISOTROPIC_TL_TV_PROJ_DPHI`, the layout of ALTA's own data files and
    /// of ours), as `brdf2data --data-file` does. Default: it is how a
    /// function file is checked against measurements.
    #[default]
    NativeData,
    /// ALTA converts from directions (`CARTESIAN` data, or a renderer that
    /// computes the function's coordinates from `(l, v)` by ALTA's maps).
    Directions,
}

impl AltaFrame {
    /// Name on the command line.
    pub fn cli_name(self) -> &'static str {
        match self {
            AltaFrame::NativeData => "native-data",
            AltaFrame::Directions => "directions",
        }
    }

    /// The words of ratbrdf's writer comment for this frame
    /// (`# ratbrdf: ... ALTA coordinates as computed from <words>`).
    pub fn comment_words(self) -> &'static str {
        match self {
            AltaFrame::NativeData => "native data files",
            AltaFrame::Directions => "directions",
        }
    }
}

/// An ALTA rational function class.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AltaPlugin {
    /// ALTA's core `rational_function` (monomials, no `--func`).
    Core,
    /// `rational_function_chebychev`.
    Chebychev,
    /// `rational_function_legendre`.
    Legendre,
    /// `rational_function_cosine` (Legendre, `cos(theta_l) cos(theta_v)` on the numerator).
    Cosine,
}

impl AltaPlugin {
    /// The `--func` argument, `None` for the core class.
    pub fn func(self) -> Option<&'static str> {
        match self {
            AltaPlugin::Core => None,
            AltaPlugin::Chebychev => Some("rational_function_chebychev"),
            AltaPlugin::Legendre => Some("rational_function_legendre"),
            AltaPlugin::Cosine => Some("rational_function_cosine"),
        }
    }

    /// The class's name (`rational_function` for the core class).
    pub fn name(self) -> &'static str {
        self.func().unwrap_or("rational_function")
    }

    /// The class a `--func` argument names: a plugin name, also as a file
    /// name (`librational_function_legendre.so`, any folder); `None` for a
    /// class that is not one of the four rational ones.
    pub fn from_func(arg: &str) -> Option<AltaPlugin> {
        let base = arg.rsplit(['/', '\\']).next().unwrap_or(arg);
        let base = base.strip_prefix("lib").unwrap_or(base);
        let base = [".so", ".dylib", ".dll"].iter().find_map(|s| base.strip_suffix(s)).unwrap_or(base);
        [AltaPlugin::Core, AltaPlugin::Chebychev, AltaPlugin::Legendre, AltaPlugin::Cosine]
            .into_iter()
            .find(|p| p.name() == base)
    }

    /// The polynomial basis of the class.
    pub fn basis(self) -> Basis {
        match self {
            AltaPlugin::Core => Basis::Monomial,
            AltaPlugin::Chebychev => Basis::Chebyshev,
            AltaPlugin::Legendre | AltaPlugin::Cosine => Basis::Legendre,
        }
    }
}

/// How ALTA's axes relate to ours: ALTA axis `i` is our axis `from[i]`,
/// negated where `negate[i]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AxisMap {
    /// Our axis behind each ALTA axis.
    pub from: Vec<usize>,
    /// Whether ALTA's axis is ours negated.
    pub negate: Vec<bool>,
}

/// ALTA's axes for our parametrization `param` seen from `frame`, or why
/// ALTA has no exact form of it. With `x = (x0, x1, x2)` our coordinates:
///
/// | ours | ALTA name | [`AltaFrame::NativeData`] | [`AltaFrame::Directions`] |
/// |---|---|---|---|
/// | native | `ISOTROPIC_TL_TV_PROJ_DPHI` | `x` | `x` |
/// | back | `SCHLICK_TL_TK_PROJ_DPHI` | `(x0, -x1, -x2)` | `(x0, -x1, x2)` |
/// | light-view | `RETRO_TL_TVL_PROJ_DPHI` | `(x0, x1, -x2)` | `x` |
/// | cartesian | `CARTESIAN` | `(v, l)` | `(v, l)` |
/// | raw | `UNKNOWN_INPUT` | `x` | `x` |
///
/// ALTA's back vector is `k = normalize(v + reflect(l))`, ours
/// `b = normalize(reflect(v) + l)`; ALTA's native-to-directions step puts
/// the view at azimuth `+dphi` where its directions-to-native step measures
/// `-dphi`, so coordinates reached from a native data file have the third
/// component negated against the same coordinates reached from directions.
/// Rusinkiewicz coordinates have no exact ALTA form: ALTA measures `phi_d`
/// of the view in the half-vector frame where ratbrdf measures it of the
/// light, half a turn apart.
pub fn axis_map(param: Parametrization, frame: AltaFrame) -> Result<AxisMap, String> {
    let native = frame == AltaFrame::NativeData;
    let (from, negate) = match param {
        Parametrization::Native => (vec![0, 1, 2], vec![false; 3]),
        Parametrization::Back => (vec![0, 1, 2], vec![false, true, native]),
        Parametrization::LightView => (vec![0, 1, 2], vec![false, false, native]),
        Parametrization::Cartesian => (vec![3, 4, 5, 0, 1, 2], vec![false; 6]),
        // ALTA copies the columns of UNKNOWN_INPUT data as they are.
        Parametrization::Raw(_) => ((0..param.dim()).collect(), vec![false; param.dim()]),
        Parametrization::Rusinkiewicz => {
            return Err("ALTA's RUSIN_TH_TD_PD measures phi_d of the view where ratbrdf measures it of the light \
                        (half a turn apart), which no change of coefficients expresses"
                .into())
        }
    };
    Ok(AxisMap { from, negate })
}

/// ALTA's term order in `dim` dimensions up to total degree `max_total`:
/// by total degree, and within one total degree by the last degree
/// ascending, then the one before it, and so on (the first degree takes what
/// is left). In 2-D: `(0,0), (1,0), (0,1), (2,0), (1,1), (0,2), ...`. This
/// is the order of ALTA's `index2degree`; it differs from ratbrdf's
/// (lexicographic within a total degree) from total degree 1 on.
pub fn alta_term_order(dim: usize, max_total: usize) -> Vec<Vec<u32>> {
    fn rec(j: usize, remaining: usize, cur: &mut Vec<u32>, out: &mut Vec<Vec<u32>>) {
        if j == 0 {
            cur[0] = remaining as u32;
            out.push(cur.clone());
            return;
        }
        for k in 0..=remaining {
            cur[j] = k as u32;
            rec(j - 1, remaining - k, cur, out);
        }
    }
    let mut out = Vec::new();
    if dim == 0 {
        return out;
    }
    let mut cur = vec![0u32; dim];
    for total in 0..=max_total {
        rec(dim - 1, total, &mut cur, &mut out);
    }
    out
}

/// Number of multi-indices of total degree at most `k` in `dim` dimensions,
/// `C(k + dim, dim)`, saturating.
pub fn terms_up_to(dim: usize, k: usize) -> usize {
    let mut c: usize = 1;
    for i in 1..=dim {
        c = match c.checked_mul(k + i) {
            Some(v) => v / i,
            None => return usize::MAX,
        };
    }
    c
}

/// How [`parse`] reads a file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// Where the file's ALTA coordinates come from. `None` (default): the
    /// frame ratbrdf's writer noted in the file, else
    /// [`AltaFrame::NativeData`] (ALTA fitting native data files, as its
    /// examples do).
    pub frame: Option<AltaFrame>,
    /// Read a parametrization this crate has no map for (`STARK_2D`,
    /// `RUSIN_TH_TD`, ...) as raw coordinates instead of refusing it: the
    /// model is then a function of the file's coordinates only. Default off.
    pub raw_coords: bool,
}

/// ALTA's input parametrizations and their dimensions (ALTA's
/// `params.cpp`), to check a `#DIM` against a name ratbrdf has no map for.
const ALTA_PARAMS: &[(&str, usize)] = &[
    ("COS_TH", 1),
    ("COS_TK", 1),
    ("COS_TLV", 1),
    ("COS_TLR", 1),
    ("RUSIN_TH_TD", 2),
    ("COS_TH_TD", 2),
    ("ISOTROPIC_TV_PROJ_DPHI", 2),
    ("STARK_2D", 2),
    ("NEUMANN_2D", 2),
    ("RUSIN_TH_TD_PD", 3),
    ("RUSIN_TH_PH_TD", 3),
    ("ISOTROPIC_TV_TL_DPHI", 3),
    ("RUSIN_VH", 3),
    ("SCHLICK_VH", 3),
    ("ISOTROPIC_TL_TV_PROJ_DPHI", 3),
    ("SCHLICK_TL_TK_PROJ_DPHI", 3),
    ("RETRO_TL_TVL_PROJ_DPHI", 3),
    ("STARK_3D", 3),
    ("NEUMANN_3D", 3),
    ("RUSIN_TH_PH_TD_PD", 4),
    ("SPHERICAL_TL_PL_TV_PV", 4),
    ("STEREOGRAPHIC", 4),
    ("CARTESIAN", 6),
];

fn bad(line: usize, msg: impl Into<String>) -> FormatError {
    FormatError::Alta { line, msg: msg.into() }
}

fn unsupported(line: usize, msg: impl Into<String>) -> FormatError {
    FormatError::AltaUnsupported { line, msg: msg.into() }
}

/// A header entry: its value and line.
#[derive(Default)]
struct Header<'a> {
    dim: Option<(&'a str, usize)>,
    param_in: Option<(&'a str, usize)>,
    param_out: Option<(&'a str, usize)>,
    cmd: Option<(&'a str, usize)>,
    /// `# ratbrdf: channels ...`
    channel_names: Option<Vec<String>>,
    /// `# ratbrdf: ... ALTA coordinates as computed from ...`
    frame: Option<AltaFrame>,
}

/// The file's lines, numbered from 1, with a cursor that skips blank ones.
struct Lines<'a> {
    lines: Vec<&'a str>,
    at: usize,
}

impl<'a> Lines<'a> {
    /// The next non-blank line and its number, or `None` at the end.
    fn next_item(&mut self) -> Option<(usize, &'a str)> {
        while self.at < self.lines.len() {
            let l = self.lines[self.at];
            self.at += 1;
            if !l.trim().is_empty() {
                return Some((self.at, l));
            }
        }
        None
    }

    /// Lines after the cursor (an upper bound on the rows still to come).
    fn remaining(&self) -> usize {
        self.lines.len() - self.at
    }

    /// The number of the last line (for errors at the end of the file;
    /// the empty piece after a final newline is not a line).
    fn last(&self) -> usize {
        self.lines.len() - usize::from(self.lines.len() > 1 && self.lines.last() == Some(&""))
    }
}

/// The `--func` argument of a `#CMD` line, if any: a single name, or a
/// bracketed list `[a, b]` (ALTA's compound functions), as written.
fn func_arg(cmd: &str) -> Option<String> {
    let mut it = cmd.split_whitespace();
    while let Some(t) = it.next() {
        if t == "--func" {
            let first = it.next()?;
            if !first.starts_with('[') {
                return Some(first.to_string());
            }
            let mut s = first.to_string();
            while !s.ends_with(']') {
                match it.next() {
                    Some(t) => {
                        s.push(' ');
                        s.push_str(t);
                    }
                    None => break,
                }
            }
            return Some(s);
        }
    }
    None
}

/// The value after `--key` in a `#CMD` line.
fn cmd_value<'a>(cmd: &'a str, key: &str) -> Option<&'a str> {
    let mut it = cmd.split_whitespace();
    while let Some(t) = it.next() {
        if t.strip_prefix("--") == Some(key) {
            return it.next();
        }
    }
    None
}

fn parse_f64(tok: &str, line: usize, what: &str) -> Result<f64, FormatError> {
    match tok.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(bad(line, format!("{what} is {v}, not a finite number"))),
        Err(_) => Err(bad(line, format!("{what} '{}' is not a number", short(tok)))),
    }
}

/// A token cut for a message.
fn short(s: &str) -> String {
    let mut t: String = s.chars().take(40).collect();
    if t.len() < s.len() {
        t.push_str("...");
    }
    t
}

/// Reads the header block (from line 2); the cursor ends on the first body line.
fn read_header<'a>(lines: &mut Lines<'a>) -> Result<Header<'a>, FormatError> {
    let mut h = Header::default();
    loop {
        let Some(&line) = lines.lines.get(lines.at) else {
            return Err(bad(lines.last(), "the file ends inside its header (no #ALTA HEADER END): truncated file?"));
        };
        let no = lines.at + 1;
        let Some(rest) = line.strip_prefix('#') else {
            // As in ALTA: the first line without '#' ends the header.
            return Ok(h);
        };
        lines.at += 1;
        if rest.starts_with(' ') || rest.is_empty() {
            let c = rest.trim();
            if let Some(names) = c.strip_prefix("ratbrdf: channels") {
                h.channel_names = Some(names.split_whitespace().map(String::from).collect());
            } else if c.starts_with("ratbrdf:") {
                if c.ends_with(AltaFrame::Directions.comment_words()) {
                    h.frame = Some(AltaFrame::Directions);
                } else if c.ends_with(AltaFrame::NativeData.comment_words()) {
                    h.frame = Some(AltaFrame::NativeData);
                }
            }
            continue;
        }
        let mut parts = rest.splitn(2, char::is_whitespace);
        let key = parts.next().unwrap_or("");
        let value = parts.next().unwrap_or("").trim();
        match key {
            "ALTA" if value.split_whitespace().eq(["HEADER", "END"]) => return Ok(h),
            "DIM" => h.dim = Some((value, no)),
            "PARAM_IN" => h.param_in = Some((value, no)),
            "PARAM_OUT" => h.param_out = Some((value, no)),
            "CMD" => h.cmd = Some((value, no)),
            // Other keys are ALTA's business (`#ALTA ... HEADER` kinds, extra arguments).
            _ => {}
        }
    }
}

/// Reads an ALTA rational function file (module docs) as a [`Model`].
///
/// ```
/// use ratbrdf_eval::alta::{parse, ReadOptions};
/// let text = "#ALTA FUNC HEADER\n#DIM 1 1\n#PARAM_IN UNKNOWN_INPUT\n#ALTA HEADER END\n\n\
///             #FUNC rational_function\n#MIN 0\n#MAX 2\n#NP 2\n#NQ 1\n0 1.5\n1 0.5\n0 2\n";
/// let m = parse(text, &ReadOptions::default())?;
/// // u = x - 1 on [0, 2]; P / Q = (1.5 + 0.5 u) / 2.
/// assert_eq!(m.eval_coords(0, &[2.0]), 1.0);
/// // Truncated: the error names the line and the problem.
/// let cut = &text[..text.len() - 4];
/// let e = parse(cut, &ReadOptions::default()).unwrap_err().to_string();
/// assert!(e.contains("line 12") && e.contains("ends after 2 of the 3 coefficient lines"), "{e}");
/// # Ok::<(), ratbrdf_eval::FormatError>(())
/// ```
pub fn parse(text: &str, opts: &ReadOptions) -> Result<Model, FormatError> {
    let all: Vec<&str> = text.split('\n').map(|l| l.strip_suffix('\r').unwrap_or(l)).collect();
    if all.first().map(|l| l.trim_end()) != Some(HEADER) {
        return Err(bad(1, format!("the first line must be exactly '{HEADER}'")));
    }
    let mut lines = Lines { lines: all, at: 1 };
    let h = read_header(&mut lines)?;
    let header_end = lines.at;

    // #DIM
    let Some((dim_text, dim_line)) = h.dim else {
        return Err(bad(header_end, "no #DIM line in the header (ALTA needs '#DIM <inputs> <outputs>')"));
    };
    let dims: Vec<&str> = dim_text.split_whitespace().collect();
    let (nx, ny) = match dims.as_slice() {
        [a, b] => match (a.parse::<usize>(), b.parse::<usize>()) {
            (Ok(a), Ok(b)) => (a, b),
            _ => return Err(bad(dim_line, format!("#DIM '{}' is not two counts", short(dim_text)))),
        },
        _ => return Err(bad(dim_line, format!("#DIM '{}' is not two counts", short(dim_text)))),
    };
    if !(1..=MAX_DIM).contains(&nx) {
        return Err(bad(dim_line, format!("#DIM gives {nx} inputs; a model has 1 to {MAX_DIM}")));
    }
    if !(1..=MAX_CHANNELS).contains(&ny) {
        return Err(bad(dim_line, format!("#DIM gives {ny} outputs; a model has 1 to {MAX_CHANNELS} channels")));
    }
    // Each channel needs at least four lines (#NP, #NQ, one row each).
    if ny.saturating_mul(4) > lines.remaining() {
        return Err(bad(
            dim_line,
            format!("#DIM announces {ny} channels but only {} lines follow the header", lines.remaining()),
        ));
    }

    // The class, from #CMD's --func.
    let (cmd, cmd_line) = h.cmd.unwrap_or(("", header_end));
    let plugin = match func_arg(cmd) {
        None => AltaPlugin::Core,
        Some(f) if f.starts_with('[') => {
            return Err(unsupported(
                cmd_line,
                format!(
                    "--func {f} is a compound of ALTA functions; ratbrdf reads ALTA's rational functions only \
                     (rational_function, rational_function_chebychev, _legendre, _cosine)"
                ),
            ))
        }
        Some(f) => AltaPlugin::from_func(&f).ok_or_else(|| {
            let kind = if f.contains("nonlinear") { "a nonlinear function" } else { "not a rational function" };
            unsupported(
                cmd_line,
                format!(
                    "ALTA class {f} is {kind}; ratbrdf reads ALTA's rational functions only (rational_function, \
                     rational_function_chebychev, _legendre, _cosine)"
                ),
            )
        })?,
    };

    // The parametrization.
    let (pin, pin_line) = h.param_in.unwrap_or(("UNKNOWN_INPUT", header_end));
    let pin_name = pin.split_whitespace().next().unwrap_or("UNKNOWN_INPUT");
    let known_dim = |name: &str| ALTA_PARAMS.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)).map(|&(_, d)| d);
    let raw = Parametrization::raw(nx).expect("nx checked to be 1..=MAX_DIM");
    let (param, through_raw) =
        if pin_name.eq_ignore_ascii_case("UNKNOWN_INPUT") || pin_name.eq_ignore_ascii_case("UNKNOWN") {
            (raw, false)
        } else if let Some(p) = Parametrization::from_alta_name(pin_name) {
            if p.dim() != nx {
                return Err(bad(
                    dim_line,
                    format!("#DIM gives {nx} inputs but {pin_name} (line {pin_line}) has {}", p.dim()),
                ));
            }
            (p, false)
        } else if let Some(d) = known_dim(pin_name) {
            if d != nx {
                return Err(bad(dim_line, format!("#DIM gives {nx} inputs but {pin_name} (line {pin_line}) has {d}")));
            }
            if !opts.raw_coords {
                return Err(unsupported(
                    pin_line,
                    format!(
                        "ALTA's {pin_name} parametrization has no map from directions in ratbrdf (ours: \
                     ISOTROPIC_TL_TV_PROJ_DPHI, SCHLICK_TL_TK_PROJ_DPHI, RETRO_TL_TVL_PROJ_DPHI, CARTESIAN, \
                     UNKNOWN_INPUT); read it as a function of its {nx} coordinates with the raw-coordinates option \
                     (`ratbrdf convert-model --raw-coords`, `alta::ReadOptions::raw_coords`)"
                    ),
                ));
            }
            (raw, true)
        } else {
            return Err(bad(pin_line, format!("unknown #PARAM_IN '{}'", short(pin_name))));
        };
    let frame = opts.frame.or(h.frame).unwrap_or_default();
    let map = axis_map(param, frame).map_err(|why| unsupported(pin_line, why))?;
    let prefactor = match plugin {
        AltaPlugin::Cosine if through_raw => {
            return Err(unsupported(
                pin_line,
                format!(
                    "rational_function_cosine multiplies by cos(theta_l) cos(theta_v), taken from {pin_name}'s \
                     directions, which raw coordinates do not have"
                ),
            ))
        }
        AltaPlugin::Cosine if !param.is_raw() => Prefactor::CosLCosV,
        _ => Prefactor::None,
    };

    // #FUNC, #MIN, #MAX.
    let truncated = |lines: &Lines, what: &str| bad(lines.last(), format!("the file ends before {what} (truncated)"));
    let (func_line, l) = lines.next_item().ok_or_else(|| truncated(&lines, "#FUNC"))?;
    let mut t = l.split_whitespace();
    if t.next() != Some("#FUNC") {
        return Err(bad(func_line, format!("expected '#FUNC rational_function', found '{}'", short(l.trim()))));
    }
    match t.next() {
        Some("rational_function") => {}
        Some(other) => {
            return Err(unsupported(
                func_line,
                format!(
                    "#FUNC {} is not a rational function; ratbrdf reads ALTA's rational functions only",
                    short(other)
                ),
            ))
        }
        None => return Err(bad(func_line, "#FUNC without a class name")),
    }
    let mut corner = |key: &str| -> Result<(Vec<f64>, usize), FormatError> {
        let (no, l) = lines.next_item().ok_or_else(|| truncated(&lines, key))?;
        let mut t = l.split_whitespace();
        if t.next() != Some(key) {
            return Err(bad(no, format!("expected {key}, found '{}'", short(l.trim()))));
        }
        let v: Vec<&str> = t.collect();
        if v.len() != nx {
            return Err(bad(no, format!("{key} has {} numbers; #DIM gives {nx} inputs", v.len())));
        }
        let v = v.iter().map(|s| parse_f64(s, no, key)).collect::<Result<Vec<_>, _>>()?;
        Ok((v, no))
    };
    let (lo, _) = corner("#MIN")?;
    let (hi, max_line) = corner("#MAX")?;
    for i in 0..nx {
        if !(lo[i] < hi[i]) {
            return Err(bad(
                max_line,
                format!("axis {i} has #MIN {} and #MAX {}: ALTA divides by the width, which must be > 0", lo[i], hi[i]),
            ));
        }
    }
    // Our box: ALTA's axes put back in our order, mirrored where negated.
    let mut dmin = vec![0.0; nx];
    let mut dmax = vec![0.0; nx];
    for (i, &j) in map.from.iter().enumerate() {
        (dmin[j], dmax[j]) = if map.negate[i] { (-hi[i], -lo[i]) } else { (lo[i], hi[i]) };
    }

    // The channels.
    let mut order: Vec<Vec<u32>> = Vec::new();
    let mut channels = Vec::with_capacity(ny);
    for c in 0..ny {
        let mut count = |key: &str| -> Result<(usize, usize), FormatError> {
            let what = format!("{key} of channel {c} (#DIM announces {ny})");
            let (no, l) = lines.next_item().ok_or_else(|| truncated(&lines, &what))?;
            let mut t = l.split_whitespace();
            if t.next() != Some(key) {
                return Err(bad(no, format!("expected {what}, found '{}'", short(l.trim()))));
            }
            let n = match (t.next().map(str::parse::<usize>), t.next()) {
                (Some(Ok(n)), None) => n,
                _ => return Err(bad(no, format!("{key} must be followed by one count, found '{}'", short(l.trim())))),
            };
            if n == 0 {
                return Err(bad(no, format!("{key} 0: a polynomial needs at least its constant term")));
            }
            if n > MAX_TERMS {
                return Err(bad(no, format!("{key} {n} exceeds the limit of {MAX_TERMS} terms")));
            }
            Ok((n, no))
        };
        let (np, np_line) = count("#NP")?;
        let (nq, _) = count("#NQ")?;
        let rows = np + nq;
        if rows > lines.remaining() {
            return Err(bad(
                np_line,
                format!(
                    "#NP {np} and #NQ {nq} of channel {c} need {rows} coefficient lines but only {} lines follow \
                     (truncated file, or counts larger than the rows)",
                    lines.remaining()
                ),
            ));
        }
        let need = np.max(nq);
        if order.len() < need {
            let mut k = 0;
            while terms_up_to(nx, k) < need {
                k += 1;
            }
            order = alta_term_order(nx, k);
        }
        let mut polys = [(Vec::with_capacity(np), Vec::with_capacity(np)), (Vec::with_capacity(nq), Vec::new())];
        let mut coef_lines = Vec::with_capacity(rows);
        for j in 0..rows {
            let Some((no, l)) = lines.next_item() else {
                return Err(bad(
                    lines.last(),
                    format!("the file ends after {j} of the {rows} coefficient lines of channel {c} (truncated)"),
                ));
            };
            let toks: Vec<&str> = l.split_whitespace().collect();
            if toks.first().is_some_and(|t| t.starts_with('#')) {
                return Err(bad(
                    no,
                    format!(
                        "found '{}' where coefficient line {} of {rows} of channel {c} was due (#NP {np}, #NQ {nq}): \
                         the counts are larger than the rows",
                        short(l.trim()),
                        j + 1
                    ),
                ));
            }
            if toks.len() != nx + 1 {
                return Err(bad(
                    no,
                    format!(
                        "a coefficient line of a {nx}-input function has {} fields ({nx} degrees and the coefficient), \
                         this one {}",
                        nx + 1,
                        toks.len()
                    ),
                ));
            }
            for d in &toks[..nx] {
                if d.parse::<u32>().is_err() {
                    return Err(bad(no, format!("degree '{}' is not a non-negative integer", short(d))));
                }
            }
            let a = parse_f64(toks[nx], no, "the coefficient")?;
            let (pos, which) = if j < np { (j, 0) } else { (j - np, 1) };
            polys[which].0.push(a);
            polys[which].1.push(pos);
            coef_lines.push(no);
        }
        // ALTA's normalisation by Q's constant coefficient.
        let b0 = polys[1].0[0];
        let norm = if b0.abs() > ALTA_NORMALIZE_MIN { b0 } else { 1.0 };
        let mut out = [Poly { indices: vec![], coeffs: vec![] }, Poly { indices: vec![], coeffs: vec![] }];
        for (w, (coeffs, positions)) in polys.iter().enumerate() {
            for (r, (&a, &pos)) in coeffs.iter().zip(positions).enumerate() {
                let a = a / norm;
                if a == 0.0 && pos != 0 {
                    continue;
                }
                let ka = &order[pos];
                let mut k = vec![0u32; nx];
                let mut odd = false;
                for (i, &j) in map.from.iter().enumerate() {
                    k[j] = ka[i];
                    odd ^= map.negate[i] && ka[i] % 2 == 1;
                }
                if let Some(&d) = ka.iter().find(|&&d| d as usize > MAX_DEGREE) {
                    let no = coef_lines[if w == 0 { r } else { np + r }];
                    return Err(unsupported(
                        no,
                        format!(
                            "this coefficient's term in ALTA's order has degree {d} on one axis; the evaluator \
                             takes degrees up to {MAX_DEGREE}"
                        ),
                    ));
                }
                out[w].indices.push(k);
                out[w].coeffs.push(if odd { -a } else { a });
            }
        }
        let [p, q] = out;
        let name = match &h.channel_names {
            Some(n) if n.len() == ny => n[c].clone(),
            _ => c.to_string(),
        };
        channels.push(Channel { name, p, q, stats: ChannelStats { linf: 0.0, l2: 0.0, samples: 0 } });
    }
    if let Some((no, l)) = lines.next_item() {
        return Err(bad(no, format!("'{}' after the last of the {ny} channels #DIM announces", short(l.trim()))));
    }

    let (pout, _) = h.param_out.unwrap_or(("", 0));
    let pout = pout.split_whitespace().next().unwrap_or("");
    let mut meta = vec![
        ("source".to_string(), "ALTA function file".to_string()),
        ("alta_class".into(), plugin.name().into()),
        ("alta_param_in".into(), pin_name.into()),
    ];
    if !param.is_raw() {
        meta.push(("alta_frame".into(), frame.cli_name().into()));
    }
    if !pout.is_empty() {
        meta.push(("alta_param_out".into(), pout.into()));
    }
    for key in ["L2", "Linf"] {
        if let Some(v) = cmd_value(cmd, key) {
            meta.push((format!("alta_{key}"), v.into()));
        }
    }
    let m = Model {
        parametrization: param,
        basis: plugin.basis(),
        prefactor,
        domain: DomainMap { min: dmin, max: dmax },
        output: OutputUnit::from_alta_name(pout).unwrap_or_default(),
        channels,
        meta,
    };
    m.check().map_err(FormatError::Invalid)?;
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-D Legendre file of two channels, with every part the tests damage.
    const GOOD: &str = "#ALTA FUNC HEADER\n\
        #CMD --fitter x --func rational_function_legendre --L2 0.1 --Linf 0.2\n\
        #DIM 2 2\n\
        #PARAM_IN UNKNOWN_INPUT\n\
        #ALTA HEADER END\n\
        \n\
        #FUNC rational_function\n\
        #MIN 0 -1\n\
        #MAX 2 1\n\
        #NP 3\n\
        #NQ 1\n\
        0 0 1.0\n\
        1 0 0.5\n\
        0 1 -0.25\n\
        0 0 2.0\n\
        #NP 1\n\
        #NQ 1\n\
        0 0 3.0\n\
        0 0 -1.5\n";

    fn err(text: &str) -> (usize, String) {
        match parse(text, &ReadOptions::default()) {
            Err(FormatError::Alta { line, msg }) | Err(FormatError::AltaUnsupported { line, msg }) => (line, msg),
            other => panic!("expected an ALTA error, got {other:?}"),
        }
    }

    #[test]
    fn reads_the_good_file_with_alta_order_and_normalisation() {
        let m = parse(GOOD, &ReadOptions::default()).unwrap();
        assert_eq!(m.parametrization, Parametrization::Raw(2));
        assert_eq!(m.basis, Basis::Legendre);
        // ALTA's order: (0,0) (1,0) (0,1); divided by Q's constant 2.
        assert_eq!(m.channels[0].p.indices, vec![vec![0, 0], vec![1, 0], vec![0, 1]]);
        assert_eq!(m.channels[0].p.coeffs, vec![0.5, 0.25, -0.125]);
        assert_eq!(m.channels[0].q.coeffs, vec![1.0]);
        // A negative constant of Q flips both polynomials, as in ALTA: Q > 0.
        assert_eq!((m.channels[1].p.coeffs[0], m.channels[1].q.coeffs[0]), (-2.0, 1.0));
        // u = (x - 1, y): at x = (2, 1), P = 0.5 + 0.25 - 0.125.
        assert_eq!(m.eval_coords(0, &[2.0, 1.0]), 0.625);
        // Clamped outside the box where ALTA extrapolates.
        assert_eq!(m.eval_coords(0, &[4.0, 1.0]), 0.625);
        assert!(m.meta.contains(&("alta_L2".into(), "0.1".into())));
        // CRLF line ends read the same.
        assert_eq!(parse(&GOOD.replace('\n', "\r\n"), &ReadOptions::default()).unwrap(), m);
    }

    #[test]
    fn truncated_files_name_the_line() {
        // Cut inside the header, before #FUNC, inside the rows, before the second channel.
        for (cut, line, what) in [
            ("#DIM 2 2", 3, "ends inside its header"),
            ("#ALTA HEADER END\n", 3, "lines follow the header"),
            ("0 1 -0.25\n", 14, "ends after 3 of the 4 coefficient lines"),
            ("0 0 2.0\n", 15, "ends before #NP of channel 1"),
        ] {
            let end = GOOD.find(cut).unwrap() + cut.len();
            let (l, msg) = err(&GOOD[..end]);
            assert_eq!(l, line, "{cut:?}: {msg}");
            assert!(msg.contains(what), "{cut:?}: {msg}");
        }
    }

    #[test]
    fn counts_larger_than_the_rows_are_refused_before_allocating() {
        let (l, msg) = err(&GOOD.replace("#NP 3", "#NP 4"));
        assert_eq!(l, 16, "{msg}");
        assert!(msg.contains("counts are larger than the rows"), "{msg}");
        let (l, msg) = err(&GOOD.replace("#NP 3", "#NP 60000"));
        assert_eq!(l, 10, "{msg}");
        assert!(msg.contains("need 60001 coefficient lines but only 9 lines follow"), "{msg}");
        let (l, msg) = err(&GOOD.replace("#NP 3", "#NP 18446744073709551615"));
        assert_eq!(l, 10);
        assert!(msg.contains("exceeds the limit"), "{msg}");
        let (l, msg) = err(&GOOD.replace("#DIM 2 2", "#DIM 2 4000"));
        assert_eq!(l, 3);
        assert!(msg.contains("4000 channels but only"), "{msg}");
        let (_, msg) = err(&GOOD.replace("#NP 1\n#NQ 1", "#NP 1\n#NQ 0"));
        assert!(msg.contains("#NQ 0"), "{msg}");
    }

    #[test]
    fn rows_of_the_wrong_width_and_bad_numbers() {
        let (l, msg) = err(&GOOD.replace("1 0 0.5\n", "1 0.5\n"));
        assert_eq!(l, 13);
        assert!(msg.contains("has 3 fields") && msg.contains("this one 2"), "{msg}");
        let (l, msg) = err(&GOOD.replace("1 0 0.5\n", "1 0 0.5 7\n"));
        assert_eq!((l, msg.contains("this one 4")), (13, true), "{msg}");
        let (l, msg) = err(&GOOD.replace("1 0 0.5\n", "1 x 0.5\n"));
        assert_eq!((l, msg.contains("degree 'x'")), (13, true), "{msg}");
        let (l, msg) = err(&GOOD.replace("1 0 0.5\n", "1 0 nan\n"));
        assert_eq!((l, msg.contains("not a finite number")), (13, true), "{msg}");
        let (l, msg) = err(&GOOD.replace("#MIN 0 -1", "#MIN 0"));
        assert_eq!((l, msg.contains("#MIN has 1 numbers")), (8, true), "{msg}");
        let (l, msg) = err(&GOOD.replace("#MAX 2 1", "#MAX 2 -1"));
        assert_eq!((l, msg.contains("width")), (9, true), "{msg}");
        let (l, msg) = err(&format!("{GOOD}0 0 1\n"));
        assert_eq!((l, msg.contains("after the last of the 2 channels")), (20, true), "{msg}");
        let (l, msg) = err(&GOOD.replace("#FUNC rational_function", "#MIN 0 1"));
        assert_eq!((l, msg.contains("expected '#FUNC")), (7, true), "{msg}");
        let (l, _) = err(&GOOD.replace("#ALTA FUNC HEADER", "#ALTA FUNC HEADERS"));
        assert_eq!(l, 1);
    }

    #[test]
    fn dim_must_agree_with_the_parametrization() {
        let (l, msg) = err(&GOOD.replace("UNKNOWN_INPUT", "SCHLICK_TL_TK_PROJ_DPHI"));
        assert_eq!(l, 3);
        assert!(msg.contains("#DIM gives 2 inputs but SCHLICK_TL_TK_PROJ_DPHI (line 4) has 3"), "{msg}");
        let (l, msg) = err(&GOOD.replace("UNKNOWN_INPUT", "RUSIN_TH_TD_PD"));
        assert_eq!((l, msg.contains("has 3")), (3, true), "{msg}");
        let (l, msg) = err(&GOOD.replace("#DIM 2 2", "#DIM 7 2"));
        assert_eq!((l, msg.contains("1 to 6")), (3, true), "{msg}");
        let (l, msg) = err(&GOOD.replace("#DIM 2 2", "#DIM two 2"));
        assert_eq!((l, msg.contains("not two counts")), (3, true), "{msg}");
        let (l, msg) = err(&GOOD.replace("#DIM 2 2\n", ""));
        assert_eq!((l, msg.contains("no #DIM")), (4, true), "{msg}");
        let (l, msg) = err(&GOOD.replace("UNKNOWN_INPUT", "NO_SUCH_PARAM"));
        assert_eq!((l, msg.contains("unknown #PARAM_IN")), (4, true), "{msg}");
    }

    #[test]
    fn unsupported_classes_and_parametrizations_say_why() {
        let (l, msg) = err(&GOOD.replace("rational_function_legendre", "nonlinear_function_blinn"));
        assert_eq!(l, 2);
        assert!(msg.contains("nonlinear_function_blinn is a nonlinear function"), "{msg}");
        let (l, msg) = err(&GOOD.replace("#FUNC rational_function", "#FUNC nonlinear_function_diffuse"));
        assert_eq!(
            (l, msg.contains("#FUNC nonlinear_function_diffuse is not a rational function")),
            (7, true),
            "{msg}"
        );
        let stark = GOOD.replace("UNKNOWN_INPUT", "STARK_2D");
        let (l, msg) = err(&stark);
        assert_eq!((l, msg.contains("STARK_2D parametrization has no map")), (4, true), "{msg}");
        let raw = ReadOptions { raw_coords: true, ..ReadOptions::default() };
        assert_eq!(parse(&stark, &raw).unwrap().parametrization, Parametrization::Raw(2));
        let cosine = stark.replace("rational_function_legendre", "rational_function_cosine");
        assert!(matches!(parse(&cosine, &raw), Err(FormatError::AltaUnsupported { line: 4, .. })));
        // The cosine class on UNKNOWN_INPUT: ALTA applies no factor.
        let plain = GOOD.replace("rational_function_legendre", "librational_function_cosine.so");
        assert_eq!(parse(&plain, &ReadOptions::default()).unwrap().prefactor, Prefactor::None);
    }

    #[test]
    fn alta_order_enumerates_each_block_once() {
        for dim in 1..=4 {
            let o = alta_term_order(dim, 5);
            assert_eq!(o.len(), terms_up_to(dim, 5));
            let set: std::collections::HashSet<_> = o.iter().collect();
            assert_eq!(set.len(), o.len());
        }
        assert_eq!(alta_term_order(2, 2), vec![vec![0, 0], vec![1, 0], vec![0, 1], vec![2, 0], vec![1, 1], vec![0, 2]]);
    }
}
