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
