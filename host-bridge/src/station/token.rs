//! The station's token: read from its file as every input is checked (a regular file, not
//! too large, not readable by others, one token of enough characters), and compared in
//! constant time. `Authorization: Bearer TOKEN`, the scheme in any case (RFC 7235).

use std::io::Read;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

/// Largest token file accepted \[bytes\].
pub const MAX_TOKEN_FILE: u64 = 4096;
/// Fewest characters a token may have.
pub const MIN_TOKEN_CHARS: usize = 16;

/// Why a `--token-file` is refused; shown `--token-file FILE: why`.
#[derive(Debug)]
pub enum TokenFileError {
    /// Not a regular file, or not readable.
    Input(crate::files::InputError),
    /// Reading it failed.
    Read(PathBuf, std::io::Error),
    /// Group or others may read or change it (its mode).
    Mode(PathBuf, u32),
    /// Longer than [`MAX_TOKEN_FILE`] (its length, when known before reading).
    TooLong(PathBuf, Option<u64>),
    /// Not UTF-8.
    NotUtf8(PathBuf),
    /// Nothing but white space.
    Empty(PathBuf),
    /// A character that is not printable ASCII (a space, a second line).
    Character(PathBuf, char),
    /// Fewer than [`MIN_TOKEN_CHARS`] characters (how many).
    Short(PathBuf, usize),
}

impl std::fmt::Display for TokenFileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let named = |f: &mut std::fmt::Formatter<'_>, p: &Path| write!(f, "--token-file {}: ", p.display());
        match self {
            Self::Input(e) => write!(f, "--token-file {e}"),
            Self::Read(p, e) => named(f, p).and_then(|()| write!(f, "{e}")),
            Self::Mode(p, mode) => named(f, p).and_then(|()| {
                write!(f, "its mode {mode:o} lets others read or change it; chmod 600 {}", p.display())
            }),
            Self::TooLong(p, Some(n)) => named(f, p).and_then(|()| {
                write!(f, "{n} bytes; a token file holds one token (at most {MAX_TOKEN_FILE} bytes)")
            }),
            Self::TooLong(p, None) => named(f, p)
                .and_then(|()| write!(f, "longer than {MAX_TOKEN_FILE} bytes; a token file holds one token")),
            Self::NotUtf8(p) => named(f, p).and_then(|()| write!(f, "not UTF-8; expected one token")),
            Self::Empty(p) => named(f, p).and_then(|()| write!(f, "empty; expected one token")),
            Self::Character(p, c) => named(f, p).and_then(|()| {
                write!(
                    f,
                    "the token holds {c:?}; expected one token of printable ASCII on one line (no spaces)"
                )
            }),
            Self::Short(p, n) => named(f, p).and_then(|()| {
                write!(
                    f,
                    "the token has {n} characters, fewer than {MIN_TOKEN_CHARS}: it could be guessed \
                     (make one with: head -c 24 /dev/urandom | base64 > FILE)"
                )
            }),
        }
    }
}

impl std::error::Error for TokenFileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Input(e) => Some(e),
            Self::Read(_, e) => Some(e),
            _ => None,
        }
    }
}

/// Reads the token of `--token-file`; the reason (naming the file) if it is not fit.
pub fn read_token_file(path: &Path) -> Result<String, TokenFileError> {
    let p = || path.to_path_buf();
    let f = crate::files::open_input(path, "a file holding the token").map_err(TokenFileError::Input)?;
    let meta = f.metadata().map_err(|e| TokenFileError::Read(p(), e))?;
    let mode = meta.permissions().mode();
    if mode & 0o077 != 0 {
        return Err(TokenFileError::Mode(p(), mode & 0o777));
    }
    if meta.len() > MAX_TOKEN_FILE {
        return Err(TokenFileError::TooLong(p(), Some(meta.len())));
    }
    let mut bytes = Vec::new();
    f.take(MAX_TOKEN_FILE + 1).read_to_end(&mut bytes).map_err(|e| TokenFileError::Read(p(), e))?;
    if bytes.len() as u64 > MAX_TOKEN_FILE {
        return Err(TokenFileError::TooLong(p(), None));
    }
    let text = String::from_utf8(bytes).map_err(|_| TokenFileError::NotUtf8(p()))?;
    let t = text.trim();
    if t.is_empty() {
        return Err(TokenFileError::Empty(p()));
    }
    if let Some(c) = t.chars().find(|c| !c.is_ascii_graphic()) {
        return Err(TokenFileError::Character(p(), c));
    }
    if t.len() < MIN_TOKEN_CHARS {
        return Err(TokenFileError::Short(p(), t.len()));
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
    use crate::files::{FileKind, InputFault};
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
        type Kind = fn(&TokenFileError) -> bool;
        let input = |e: &TokenFileError, k: FileKind| matches!(e, TokenFileError::Input(i) if matches!(i.fault, InputFault::NotRegular { kind, .. } if kind == k));
        let cases: [(PathBuf, Kind); 9] = [
            (write("open", b"0123456789abcdefXYZ\n", 0o644), |e| matches!(e, TokenFileError::Mode(_, 0o644))),
            (write("short", b"s3cret\n", 0o600), |e| matches!(e, TokenFileError::Short(_, 6))),
            (write("empty", b"\n", 0o600), |e| matches!(e, TokenFileError::Empty(_))),
            (write("two", b"0123456789abcdef XYZ\n", 0o600), |e| {
                matches!(e, TokenFileError::Character(_, ' '))
            }),
            (write("bin", b"\xff\xfe0123456789abcdef", 0o600), |e| matches!(e, TokenFileError::NotUtf8(_))),
            (write("big", &[b'a'; 5000], 0o600), |e| matches!(e, TokenFileError::TooLong(_, Some(5000)))),
            (
                d.clone(),
                |e| matches!(e, TokenFileError::Input(i) if i.fault.to_string().starts_with("is a directory")),
            ),
            (
                Path::new("/dev/zero").to_path_buf(),
                |e| matches!(e, TokenFileError::Input(i) if i.fault.to_string().starts_with("is a character device")),
            ),
            (d.join("missing"), |e| matches!(e, TokenFileError::Input(i) if i.is_missing())),
        ];
        for (p, kind) in cases {
            let e = read_token_file(&p).unwrap_err();
            assert!(kind(&e), "{}: {e:?}", p.display());
            assert!(e.to_string().starts_with(&format!("--token-file {}: ", p.display())), "{e}");
        }
        let e = read_token_file(&d.join("open")).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "--token-file {0}: its mode 644 lets others read or change it; chmod 600 {0}",
                d.join("open").display()
            )
        );
        let fifo = d.join("fifo");
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        let e = read_token_file(&fifo).unwrap_err();
        assert!(input(&e, FileKind::Fifo), "{e}");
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
