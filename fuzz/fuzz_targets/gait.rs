//! A gait file's text: parsed, and when it parses, checked against RABBIT.
#![no_main]
use hzd_ndob::model::AnyModel;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(AnyModel::N5(m)) = AnyModel::load("rabbit") else {
        return;
    };
    if let Ok(f) = hzd_ndob::gait::GaitFile::parse(text, "fuzz.toml") {
        let _ = f.to_gait(&m, "fuzz.toml");
    }
});
