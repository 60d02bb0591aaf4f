//! Model files as a renderer loads them (`ratbrdf_eval::format::decode`:
//! binary `.rbrdf` and JSON). A decoded model must pass its own check,
//! evaluate without panicking and survive a binary round trip.
#![no_main]
use libfuzzer_sys::fuzz_target;
use ratbrdf_eval::format;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(m) = format::decode(bytes) {
        m.check().expect("a decoded model passes Model::check");
        let ev = m.evaluator();
        for c in 0..m.channels.len() {
            let _ = ev.eval(c, [0.3, 0.0, 0.9], [-0.2, 0.1, 0.95]);
        }
        let again = format::decode(&format::encode_binary(&m).expect("a checked model encodes")).expect("round trip");
        assert_eq!(again, m);
    }
});
