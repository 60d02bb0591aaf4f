//! docs/format.md must stay true: its worked JSON example decodes, and its
//! hex dump is exactly the binary encoding of that model.

use std::path::Path;

fn doc() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/format.md")).unwrap()
}

/// The first fenced block of `lang` after the heading `## 4.`.
fn block(text: &str, lang: &str) -> String {
    let sec = &text[text.find("## 4.").expect("section 4")..];
    let start = sec.find(&format!("```{lang}\n")).expect("block") + lang.len() + 4;
    let end = start + sec[start..].find("```").unwrap();
    sec[start..end].to_string()
}

/// Bytes of a dump whose lines are `offset: hex bytes ... description`;
/// `|` separates groups, `"..."` shows string bytes as text.
fn dump_bytes(dump: &str) -> Vec<u8> {
    let mut out = vec![];
    for line in dump.lines() {
        let Some((off, rest)) = line.split_once(": ") else { continue };
        if off.len() != 4 || !off.chars().all(|c| c.is_ascii_hexdigit()) {
            continue;
        }
        // The description starts after a run of 3+ spaces.
        let data = rest.split("   ").next().unwrap();
        let mut it = data.chars().peekable();
        let mut tok = String::new();
        while let Some(c) = it.next() {
            if c == '"' {
                for d in it.by_ref() {
                    if d == '"' {
                        break;
                    }
                    out.push(d as u8);
                }
            } else if c.is_ascii_hexdigit() {
                tok.push(c);
                if tok.len() == 2 {
                    out.push(u8::from_str_radix(&tok, 16).unwrap());
                    tok.clear();
                }
            }
        }
    }
    out
}

#[test]
fn worked_example_matches_the_encoders() {
    let text = doc();
    let json = block(&text, "json");
    let model = ratbrdf_eval::format::decode(json.as_bytes()).expect("the JSON example decodes");
    let bin = ratbrdf_eval::format::encode_binary(&model).unwrap();
    let sec = &text[text.find("## 4.").unwrap()..];
    let dump_start = sec.find("```\n0000:").expect("hex dump") + 4;
    let dump = &sec[dump_start..dump_start + sec[dump_start..].find("```").unwrap()];
    let documented = dump_bytes(dump);
    let hex: Vec<String> = bin.iter().map(|b| format!("{b:02x}")).collect();
    let doc_hex: Vec<String> = documented.iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(documented, bin, "actual encoding:\n{}\ndocumented:\n{}", hex.join(" "), doc_hex.join(" "));
    assert_eq!(ratbrdf_eval::format::decode(&documented).unwrap(), model);
}

/// Section 4.1: one direction pair in every parametrization, its coordinates
/// and the value of the section's model written in that parametrization.
/// The rows of the table must be what the evaluator computes (to the 15
/// significant digits printed).
#[test]
fn every_parametrization_worked_example_matches() {
    use ratbrdf_eval::{Channel, ChannelStats, DomainMap, Model, OutputUnit, Parametrization, Poly, Prefactor};
    let text = doc();
    let sec = &text[text.find("### 4.1").expect("section 4.1")..];
    let sec = &sec[..sec[1..].find("\n## ").map_or(sec.len(), |i| i + 1)];
    let wi = [0.65f64.sin(), 0.0, 0.65f64.cos()];
    let wo = [0.4f64.sin() * 0.5f64.cos(), 0.4f64.sin() * 0.5f64.sin(), 0.4f64.cos()];
    let mut seen = 0;
    for p in Parametrization::ALL {
        let dim = p.dim();
        let mut idx1 = vec![0u32; dim];
        idx1[1] = 1;
        let m = Model {
            parametrization: p,
            basis: ratbrdf_eval::Basis::Chebyshev,
            prefactor: Prefactor::CosLCosV,
            domain: DomainMap { min: vec![-2.0; dim], max: vec![2.0; dim] },
            output: OutputUnit::InvSteradian,
            channels: vec![Channel {
                name: "0".into(),
                p: Poly { indices: vec![vec![0; dim], idx1], coeffs: vec![2.0, 1.0] },
                q: Poly { indices: vec![vec![0; dim]], coeffs: vec![4.0] },
                stats: ChannelStats::default(),
            }],
            meta: vec![],
        };
        let mut x = vec![0.0; dim];
        p.from_dirs(&ratbrdf_eval::Dirs { l: wi, v: wo }, &mut x);
        let f = m.eval(0, wi, wo);
        let row = sec
            .lines()
            .find(|l| l.starts_with(&format!("| `{}` |", p.cli_name())))
            .unwrap_or_else(|| panic!("no row for {} in section 4.1; computed x = {x:?}, f = {f:.15e}", p.cli_name()));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let xs: Vec<f64> = cells[2].split(',').map(|t| t.trim().parse().unwrap()).collect();
        let fd: f64 = cells[3].parse().unwrap();
        assert_eq!(xs.len(), dim, "{row}");
        for (a, b) in xs.iter().zip(&x) {
            assert!((a - b).abs() <= 1e-14 * b.abs().max(1.0), "{}: documented {a}, computed {b:.15e}", p.cli_name());
        }
        assert!((fd - f).abs() <= 1e-14 * f.abs(), "{}: documented f {fd}, computed {f:.15e}", p.cli_name());
        seen += 1;
    }
    assert_eq!(seen, 5);
}
