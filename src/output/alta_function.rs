//! ALTA's rational-function text layout (`.brdf`, `.func`), write only.

use ratbrdf_eval::{Basis, Model};
use std::io::Write;

/// ALTA's function-file layout: the `#ALTA FUNC HEADER` block, then per
/// channel the numerator and denominator terms, one `k1 .. kd coefficient`
/// line each. The domain box and prefactor are given as header lines, since
/// ALTA's own rational functions rescale by the data's bounding box too.
pub fn write_alta_function(m: &Model, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "#ALTA FUNC HEADER")?;
    writeln!(w, "#CMD ratbrdf {}", env!("CARGO_PKG_VERSION"))?;
    writeln!(w, "#DIM {} {}", m.dim(), m.channels.len())?;
    writeln!(w, "#PARAM_IN  {}", m.parametrization.alta_name())?;
    writeln!(w, "#ALTA HEADER END")?;
    writeln!(w)?;
    let func = match m.basis {
        Basis::Chebyshev => "rational_function_chebychev",
        Basis::Legendre => "rational_function_legendre",
        Basis::Monomial => "rational_function",
    };
    writeln!(w, "#FUNC {func}")?;
    writeln!(w, "#BASIS {}", m.basis.name().to_uppercase())?;
    writeln!(w, "#PREFACTOR {}", m.prefactor.name())?;
    let f = |v: &[f64]| v.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(" ");
    writeln!(w, "#MIN {}", f(&m.domain.min))?;
    writeln!(w, "#MAX {}", f(&m.domain.max))?;
    for ch in &m.channels {
        writeln!(w, "#NP {}", ch.p.coeffs.len())?;
        writeln!(w, "#NQ {}", ch.q.coeffs.len())?;
        for poly in [&ch.p, &ch.q] {
            for (k, c) in poly.indices.iter().zip(&poly.coeffs) {
                let ks: Vec<String> = k.iter().map(|x| x.to_string()).collect();
                writeln!(w, "{} {c:e}", ks.join(" "))?;
            }
        }
    }
    Ok(())
}
