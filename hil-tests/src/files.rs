//! Input and output files of the host tools: inputs are regular files of bounded size, read
//! whole; outputs go to a temporary file in the target's directory, renamed over the target
//! only when complete, and never onto an input or another output.

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Largest input file read [bytes] (a CSV of 64 MiB is some 10⁶ rows).
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// Longest error message shown [characters]; an input's long text is cut, not echoed whole.
pub const MAX_MESSAGE_CHARS: usize = 400;

/// `msg` cut to [`MAX_MESSAGE_CHARS`], saying how much was left out.
pub fn cut_message(msg: &str) -> String {
    let n = msg.chars().count();
    if n <= MAX_MESSAGE_CHARS {
        return msg.to_string();
    }
    let head: String = msg.chars().take(MAX_MESSAGE_CHARS).collect();
    format!("{head}… ({} more characters not shown)", n - MAX_MESSAGE_CHARS)
}

/// 1-based line and column (in characters) of byte `offset` of `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[start..].chars().count() + 1)
}

/// An input file's text, for the place of an error in it.
pub struct Place<'a> {
    pub path: &'a Path,
    pub text: &'a str,
}

impl Place<'_> {
    /// `FILE:LINE:COLUMN: what` for the value at `span` (`what` cut to [`MAX_MESSAGE_CHARS`]).
    pub fn at(&self, span: std::ops::Range<usize>, what: &str) -> String {
        let (line, col) = line_col(self.text, span.start);
        format!("{}:{line}:{col}: {}", self.path.display(), cut_message(what))
    }

    /// `v` if it is within the crane's envelope for `q` (`crate::envelope`), else its error.
    pub fn within(
        &self,
        params: &model_core::Params,
        v: &toml::Spanned<f32>,
        q: crate::envelope::Quantity,
        what: &str,
    ) -> Result<f32, String> {
        match crate::envelope::outside(params, q, f64::from(*v.get_ref())) {
            Some(m) => Err(self.at(v.span(), &format!("{what} = {}: {m}", v.get_ref()))),
            None => Ok(*v.get_ref()),
        }
    }
}

/// Reads a whole input file as UTF-8: it must be a regular file of at most
/// [`MAX_INPUT_BYTES`]; errors are one line `FILE:LINE:COLUMN: what`.
pub fn read_input(path: &Path) -> Result<String, String> {
    read_input_at(path).map_err(|(line, col, what)| format!("{}:{line}:{col}: {what}", path.display()))
}

/// [`read_input`] with the error's line, column and message apart.
pub fn read_input_at(path: &Path) -> Result<String, (usize, usize, String)> {
    let at = |what: String| (1, 1, what);
    let meta = fs::metadata(path).map_err(|e| at(format!("cannot read: {e}")))?;
    if !meta.is_file() {
        return Err(at(format!("{}; expected a regular file", kind(&meta))));
    }
    if meta.len() > MAX_INPUT_BYTES {
        return Err(at(format!("{} bytes; inputs are at most {MAX_INPUT_BYTES} bytes", meta.len())));
    }
    let bytes = fs::read(path).map_err(|e| at(format!("cannot read: {e}")))?;
    String::from_utf8(bytes).map_err(|e| {
        let ok = e.utf8_error().valid_up_to();
        let text = String::from_utf8_lossy(&e.as_bytes()[..ok]).into_owned();
        let (line, col) = line_col(&text, ok);
        (line, col, "not UTF-8 text".into())
    })
}

fn kind(meta: &fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_dir() {
        "is a directory"
    } else if t.is_fifo() {
        "is a FIFO"
    } else if t.is_socket() {
        "is a socket"
    } else if t.is_block_device() || t.is_char_device() {
        "is a device"
    } else {
        "is not a regular file"
    }
}

/// The file `p` names, for comparisons: (device, inode) when it exists, else its canonical
/// directory and name.
fn identity(p: &Path) -> Option<Identity> {
    use std::os::unix::fs::MetadataExt;
    if let Ok(m) = fs::metadata(p) {
        return Some(Identity::Inode(m.dev(), m.ino()));
    }
    let name = p.file_name()?;
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    Some(Identity::Path(fs::canonicalize(dir).ok()?.join(name)))
}

#[derive(PartialEq)]
enum Identity {
    Inode(u64, u64),
    Path(PathBuf),
}

/// Refuses outputs that are one of the inputs or each other (`-`, standard output, counts
/// once). Each entry is (option or role, path).
pub fn check_outputs(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> Result<(), String> {
    for (i, (what, p)) in outputs.iter().enumerate() {
        if p.as_os_str() == "-" {
            if let Some((other, _)) = outputs[..i].iter().find(|(_, q)| q.as_os_str() == "-") {
                return Err(format!("{what} -: {other} already writes to standard output"));
            }
            continue;
        }
        if p.as_os_str().as_encoded_bytes().ends_with(b"/") || p.file_name().is_none() {
            return Err(format!("{what} {}: names a directory; expected a file name", p.display()));
        }
        if let Ok(m) = fs::metadata(p) {
            if !m.is_file() {
                return Err(format!("{what} {}: {}; expected a regular file", p.display(), kind(&m)));
            }
        }
        let Some(id) = identity(p) else { continue };
        for (role, q) in inputs {
            if identity(q).is_some_and(|j| j == id) {
                return Err(format!(
                    "{what} {}: is also the {role}; choose another output path",
                    p.display()
                ));
            }
        }
        for (other, q) in &outputs[..i] {
            if q.as_os_str() != "-" && identity(q).is_some_and(|j| j == id) {
                return Err(format!("{what} {}: is also {other}; choose another output path", p.display()));
            }
        }
    }
    Ok(())
}

/// An output being written: standard output, or a temporary file renamed over the target by
/// [`Output::commit`] (dropped uncommitted, the temporary file is removed).
pub struct Output {
    inner: Inner,
}

enum Inner {
    Stdout(io::BufWriter<io::Stdout>),
    File { file: io::BufWriter<File>, tmp: PathBuf, target: PathBuf, done: bool },
}

impl Output {
    /// `-` is standard output; otherwise the temporary file is created now.
    pub fn create(what: &str, path: &Path) -> Result<Output, String> {
        if path.as_os_str() == "-" {
            return Ok(Output { inner: Inner::Stdout(io::BufWriter::new(io::stdout())) });
        }
        let name = path.file_name().ok_or_else(|| format!("{what} {}: not a file name", path.display()))?;
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".tmp{}", std::process::id()));
        let tmp = path.with_file_name(tmp_name);
        let file =
            File::create(&tmp).map_err(|e| format!("{what} {}: cannot create: {e}", path.display()))?;
        Ok(Output {
            inner: Inner::File {
                file: io::BufWriter::new(file),
                tmp,
                target: path.to_path_buf(),
                done: false,
            },
        })
    }

    /// Flushes and renames the temporary file over the target.
    pub fn commit(mut self) -> io::Result<()> {
        match &mut self.inner {
            Inner::Stdout(s) => s.flush(),
            Inner::File { file, tmp, target, done } => {
                file.flush()?;
                file.get_ref().sync_all()?;
                fs::rename(&*tmp, &*target)?;
                *done = true;
                Ok(())
            }
        }
    }
}

impl Write for Output {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match &mut self.inner {
            Inner::Stdout(s) => s.write(buf),
            Inner::File { file, .. } => file.write(buf),
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        match &mut self.inner {
            Inner::Stdout(s) => s.flush(),
            Inner::File { file, .. } => file.flush(),
        }
    }
}

impl Drop for Output {
    fn drop(&mut self) {
        if let Inner::File { tmp, done: false, .. } = &self.inner {
            let _ = fs::remove_file(tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_count_characters_and_a_bad_offset_does_not_panic() {
        assert_eq!(line_col("ab\nçd = x", 9), (2, 6));
        assert_eq!(line_col("ç", 1), (1, 1));
        assert_eq!(line_col("a", 99), (1, 2));
    }

    #[test]
    fn an_uncommitted_output_leaves_nothing_and_a_committed_one_replaces_the_target() {
        let dir = std::env::temp_dir().join(format!("hil-files-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let target = dir.join("out.csv");
        fs::write(&target, "old").unwrap();
        let mut o = Output::create("--csv", &target).unwrap();
        o.write_all(b"new").unwrap();
        drop(o);
        assert_eq!(fs::read_to_string(&target).unwrap(), "old");
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 1, "the temporary file is removed");
        let mut o = Output::create("--csv", &target).unwrap();
        o.write_all(b"new").unwrap();
        o.commit().unwrap();
        assert_eq!(fs::read_to_string(&target).unwrap(), "new");
        assert!(check_outputs(&[("scenario", &target)], &[("--csv", &dir.join("./out.csv"))]).is_err());
        assert!(check_outputs(&[], &[("--csv", &dir.join("a")), ("--candump", &dir.join("a"))]).is_err());
        assert!(check_outputs(&[], &[("--csv", Path::new("-")), ("--candump", Path::new("-"))]).is_err());
        assert!(check_outputs(&[("scenario", &target)], &[("--csv", &dir.join("b"))]).is_ok());
        fs::remove_dir_all(&dir).ok();
    }
}
