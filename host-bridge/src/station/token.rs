//! The station's token: read from its file as every input is checked (a regular file, not
//! too large, not readable by others, one token of enough characters), and compared in
//! constant time. `Authorization: Bearer TOKEN`, the scheme in any case (RFC 7235).

use std::io::Read;
use std::os::unix::fs::PermissionsExt;
use std::path::Path;

/// Largest token file accepted [bytes].
pub const MAX_TOKEN_FILE: u64 = 4096;
/// Fewest characters a token may have.
pub const MIN_TOKEN_CHARS: usize = 16;

/// Reads the token of `--token-file`; the reason (naming the file) if it is not fit.
pub fn read_token_file(path: &Path) -> Result<String, String> {
    let named = |m: String| format!("--token-file {}: {m}", path.display());
    let f = crate::files::open_input(path, "a file holding the token")
        .map_err(|e| format!("--token-file {e}"))?;
    let meta = f.metadata().map_err(|e| named(e.to_string()))?;
    let mode = meta.permissions().mode();
    if mode & 0o077 != 0 {
        return Err(named(format!(
            "its mode {:o} lets others read or change it; chmod 600 {}",
            mode & 0o777,
            path.display()
        )));
    }
    if meta.len() > MAX_TOKEN_FILE {
        return Err(named(format!(
            "{} bytes; a token file holds one token (at most {MAX_TOKEN_FILE} bytes)",
            meta.len()
        )));
    }
    let mut bytes = Vec::new();
    f.take(MAX_TOKEN_FILE + 1).read_to_end(&mut bytes).map_err(|e| named(e.to_string()))?;
    if bytes.len() as u64 > MAX_TOKEN_FILE {
        return Err(named(format!("longer than {MAX_TOKEN_FILE} bytes; a token file holds one token")));
    }
    let text = String::from_utf8(bytes).map_err(|_| named("not UTF-8; expected one token".into()))?;
    let t = text.trim();
    if t.is_empty() {
        return Err(named("empty; expected one token".into()));
    }
    if let Some(c) = t.chars().find(|c| !c.is_ascii_graphic()) {
        return Err(named(format!(
            "the token holds {c:?}; expected one token of printable ASCII on one line (no spaces)"
        )));
    }
    if t.len() < MIN_TOKEN_CHARS {
        return Err(named(format!(
            "the token has {} characters, fewer than {MIN_TOKEN_CHARS}: it could be guessed \
             (make one with: head -c 24 /dev/urandom | base64 > FILE)",
            t.len()
        )));
    }
    Ok(t.to_string())
}

/// The credentials of an `Authorization` header value with the Bearer scheme (any case).
pub fn bearer(value: &str) -> Option<&str> {
    let (scheme, rest) = value.trim_start().split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| rest.trim())
}

/// `given` is `token`, compared in full whatever the first difference (timing says nothing).
pub fn matches(given: &str, token: &str) -> bool {
    given.len() == token.len() && given.bytes().zip(token.bytes()).fold(0, |a, (x, y)| a | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    #[test]
    fn token_files_are_checked_like_any_input() {
        let d = std::env::temp_dir().join(format!("hb-token-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        let write = |name: &str, body: &[u8], mode: u32| {
            let p = d.join(name);
            fs::write(&p, body).unwrap();
            fs::set_permissions(&p, fs::Permissions::from_mode(mode)).unwrap();
            p
        };
        let good = write("good", b"  0123456789abcdefXYZ\n", 0o600);
        assert_eq!(read_token_file(&good).unwrap(), "0123456789abcdefXYZ");
        for (p, why) in [
            (write("open", b"0123456789abcdefXYZ\n", 0o644), "chmod 600"),
            (write("short", b"s3cret\n", 0o600), "fewer than 16"),
            (write("empty", b"\n", 0o600), "empty"),
            (write("two", b"0123456789abcdef XYZ\n", 0o600), "no spaces"),
            (write("bin", b"\xff\xfe0123456789abcdef", 0o600), "not UTF-8"),
            (write("big", &[b'a'; 5000], 0o600), "at most 4096"),
            (d.clone(), "is a directory"),
            (Path::new("/dev/zero").to_path_buf(), "is a character device"),
            (d.join("missing"), "No such file"),
        ] {
            let e = read_token_file(&p).unwrap_err();
            assert!(e.starts_with("--token-file ") && e.contains(why), "{}: {e}", p.display());
        }
        let fifo = d.join("fifo");
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        let e = read_token_file(&fifo).unwrap_err();
        assert!(e.contains("is a FIFO"), "{e}");
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn bearer_scheme_in_any_case_and_a_full_comparison() {
        assert_eq!(bearer("Bearer abc"), Some("abc"));
        assert_eq!(bearer("bearer abc"), Some("abc"));
        assert_eq!(bearer("BEARER  abc "), Some("abc"));
        assert_eq!(bearer("Basic abc"), None);
        assert_eq!(bearer("Bearerabc"), None);
        assert!(matches("abc", "abc"));
        assert!(!matches("abd", "abc") && !matches("ab", "abc") && !matches("abcd", "abc"));
    }
}
