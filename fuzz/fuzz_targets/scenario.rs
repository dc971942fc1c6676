//! A scenario file's text: parsed, and when it parses, built on its model (no simulation:
//! the proptest layer runs them).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(sc) = hzd_ndob::scenario::Scenario::parse(text, "fuzz.toml") {
        let _ = hzd_ndob::with_model!(sc.model(), m => sc.build(m).map(|_| ()));
    }
});
