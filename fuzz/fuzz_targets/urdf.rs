//! A URDF's text, loaded with RABBIT's description (written beside it in a temporary folder).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let desc = include_str!("../../models/rabbit.toml");
    if std::fs::write(dir.join("rabbit.urdf"), data).is_err()
        || std::fs::write(dir.join("rabbit.toml"), desc).is_err()
    {
        return;
    }
    let _ = hzd_ndob::model::AnyModel::load(dir.join("rabbit.toml").to_str().unwrap_or(""));
});
