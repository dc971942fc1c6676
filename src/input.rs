//! Reading the files a run depends on (scenarios, sweeps, gaits, robot descriptions, URDFs):
//! regular files only (a FIFO would block, a device never end), each kind within a size limit,
//! and parse errors that say where, never what the file holds (a file named by mistake — or on
//! purpose, as `/proc/self/environ` — is not echoed into messages, `hz.Error` or the C error
//! buffer).

use std::io::Read;
use std::path::Path;

/// The largest scenario, sweep, gait or description file read, bytes.
pub const MAX_TEXT_FILE: u64 = 4 << 20;
/// The largest URDF read, bytes (a URDF with meshes inlined as text stays well below).
pub const MAX_URDF_FILE: u64 = 32 << 20;

/// The text of the input file `path`, at most `limit` bytes: refused (in words) if it is not a
/// regular file, is larger, or is not UTF-8. Symlinks to a regular file are followed (the user
/// named the file).
pub fn read_text(path: &Path, limit: u64) -> Result<String, String> {
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err(if meta.is_dir() {
            "is a folder, not a file".into()
        } else {
            "is not a regular file (a pipe, a device or a socket): give a file".into()
        });
    }
    if meta.len() > limit {
        return Err(format!(
            "is {} bytes, more than the {limit} an input file of this kind may have",
            meta.len()
        ));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .map_err(|e| e.to_string())?
        .take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > limit {
        return Err(format!(
            "holds more than the {limit} bytes an input file of this kind may have"
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "is not text (UTF-8): invalid byte at offset {}",
            e.utf8_error().valid_up_to()
        )
    })
}

/// 1-based line and column of a byte offset of `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before
        .rfind('\n')
        .map_or(before.len(), |i| before.len() - i - 1)
        + 1;
    (line, col)
}

/// A TOML error of a file as its place and the parser's message, without the file's line
/// (which the parser's own display quotes): `line 3, column 7: invalid type …`.
pub fn toml_error(text: &str, e: &toml::de::Error) -> String {
    // serde names Rust types; a user reads TOML.
    let message = e
        .message()
        .trim()
        .replace('\n', " ")
        .replace("expected f64", "expected a number")
        .replace("expected usize", "expected a whole number")
        .replace("expected u64", "expected a whole number")
        .replace("expected a sequence", "expected a list [ … ]")
        .replace("expected a boolean", "expected true or false");
    match e.span() {
        Some(s) => {
            let (line, column) = line_col(text, s.start);
            format!("line {line}, column {column}: {message}")
        }
        None => message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_regular_files_within_the_limit_are_read() {
        let d = std::env::temp_dir().join(format!("hzd-ndob-input-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let f = d.join("a.toml");
        std::fs::write(&f, "x = 1\n").unwrap();
        assert_eq!(read_text(&f, 100).unwrap(), "x = 1\n");
        assert!(read_text(&f, 3).unwrap_err().contains("more than the 3"));
        assert!(read_text(&d, 100).unwrap_err().contains("folder"));
        assert!(read_text(Path::new("/dev/zero"), 100)
            .unwrap_err()
            .contains("not a regular file"));
        // A /proc file reports size 0 but is read only to the limit.
        if Path::new("/proc/self/environ").exists() {
            let r = read_text(Path::new("/proc/self/status"), 10);
            assert!(r.unwrap_err().contains("more than the 10"));
        }
        #[cfg(unix)]
        {
            let fifo = d.join("fifo");
            let ok = std::process::Command::new("mkfifo").arg(&fifo).status();
            if ok.is_ok_and(|s| s.success()) {
                assert!(read_text(&fifo, 100).unwrap_err().contains("pipe"));
            }
        }
        std::fs::write(&f, [b'a', 0xff, b'b']).unwrap();
        assert!(read_text(&f, 100).unwrap_err().contains("offset 1"));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_toml_error_names_the_place_not_the_content() {
        let text = "SECRET=abc123\n";
        let e = toml::from_str::<toml::Table>(text).unwrap_err();
        let m = toml_error(text, &e);
        assert!(m.starts_with("line 1, column "), "{m}");
        assert!(!m.contains("abc123"), "{m}");
    }
}
