//! A biped description's text (the TOML beside a URDF).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = hzd_ndob::model::Description::from_toml(text, "fuzz.toml");
    }
});
