//! Input and output files of the host tools. Inputs must be regular files (a directory or a
//! FIFO would make a reader spin or block); text inputs are of bounded size and read whole.
//! Outputs go to a temporary file in the target's directory, renamed over the target only
//! when complete (a failed run leaves no half-written file), and never onto an input or
//! another output.

use std::fmt;
use std::fs::{self, File, Metadata};
use std::io::{self, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};

/// Largest text input read whole \[bytes\] (a CSV of 64 MiB is some 10⁶ rows).
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// Longest error message shown \[characters\]; an input's long text is cut, not echoed whole.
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

/// A place in an input file, shown `FILE:LINE:COLUMN` (1-based, columns in characters).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file.
    pub path: PathBuf,
    /// Line, from 1.
    pub line: usize,
    /// Column in characters, from 1.
    pub col: usize,
}

impl Location {
    /// The file's start, for errors about the file as a whole.
    pub fn start(path: &Path) -> Self {
        Self { path: path.to_path_buf(), line: 1, col: 1 }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.path.display(), self.line, self.col)
    }
}

/// An input file's text, for the places of errors in it.
#[derive(Clone, Copy)]
pub struct Place<'a> {
    /// The file, as errors name it.
    pub path: &'a Path,
    /// Its whole text.
    pub text: &'a str,
}

impl Place<'_> {
    /// The place of byte range `span`'s start.
    pub fn loc(&self, span: std::ops::Range<usize>) -> Location {
        let (line, col) = line_col(self.text, span.start);
        Location { path: self.path.to_path_buf(), line, col }
    }
}

/// What a path that is not a regular file is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)] // The names say it.
pub enum FileKind {
    Directory,
    Fifo,
    CharDevice,
    BlockDevice,
    Socket,
    Other,
}

impl FileKind {
    fn of(meta: &Metadata) -> Self {
        let t = meta.file_type();
        if t.is_dir() {
            Self::Directory
        } else if t.is_fifo() {
            Self::Fifo
        } else if t.is_char_device() {
            Self::CharDevice
        } else if t.is_block_device() {
            Self::BlockDevice
        } else if t.is_socket() {
            Self::Socket
        } else {
            Self::Other
        }
    }
}

impl fmt::Display for FileKind {
    /// What follows "is ".
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Directory => "a directory",
            Self::Fifo => "a FIFO",
            Self::CharDevice => "a character device",
            Self::BlockDevice => "a block device",
            Self::Socket => "a socket",
            Self::Other => "not a regular file",
        })
    }
}

/// Why an input file cannot be used. Text inputs read whole ([`read_input`]) name a place
/// (`FILE:LINE:COLUMN:`), streamed ones ([`open_input`]) the file (`FILE:`).
#[derive(Debug)]
pub struct InputError {
    /// The input.
    pub path: PathBuf,
    /// Line and column, for a text input.
    pub place: Option<(usize, usize)>,
    /// What is wrong with it.
    pub fault: InputFault,
}

/// What is wrong with an input file.
#[derive(Debug)]
pub enum InputFault {
    /// Missing, not permitted, or the read failed.
    Read(io::Error),
    /// A directory, FIFO, device or socket; `expected` says what the input should be.
    NotRegular {
        /// What it is.
        kind: FileKind,
        /// What it should be, e.g. "a candump -L log file".
        expected: String,
    },
    /// Longer than [`MAX_INPUT_BYTES`].
    TooLarge {
        /// Its length.
        bytes: u64,
    },
    /// A byte sequence that is not UTF-8 (the place is its start).
    NotUtf8,
}

impl fmt::Display for InputFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => write!(f, "cannot read: {e}"),
            Self::NotRegular { kind, expected } => write!(f, "is {kind}; expected {expected}"),
            Self::TooLarge { bytes } => {
                write!(f, "{bytes} bytes; inputs are at most {MAX_INPUT_BYTES} bytes")
            }
            Self::NotUtf8 => write!(f, "not UTF-8 text"),
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some((line, col)) = self.place {
            write!(f, ":{line}:{col}")?;
        }
        write!(f, ": {}", self.fault)
    }
}

impl std::error::Error for InputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.fault {
            InputFault::Read(e) => Some(e),
            _ => None,
        }
    }
}

impl InputError {
    /// The file does not exist (nor does a dangling link of that name).
    pub fn is_missing(&self) -> bool {
        matches!(self.fault, InputFault::Read(_)) && self.path.symlink_metadata().is_err()
    }
}

/// Opens an input file, refusing anything but a regular file (checked before opening, so a
/// FIFO cannot block the open, and again on the opened file); `expected` names what it
/// should be.
pub fn open_input(path: &Path, expected: &str) -> Result<File, InputError> {
    let err = |fault| InputError { path: path.to_path_buf(), place: None, fault };
    let refuse =
        |m: &Metadata| err(InputFault::NotRegular { kind: FileKind::of(m), expected: expected.into() });
    let meta = fs::metadata(path).map_err(|e| err(InputFault::Read(e)))?;
    if !meta.is_file() {
        return Err(refuse(&meta));
    }
    let f = File::open(path).map_err(|e| err(InputFault::Read(e)))?;
    let meta = f.metadata().map_err(|e| err(InputFault::Read(e)))?;
    if !meta.is_file() {
        return Err(refuse(&meta));
    }
    Ok(f)
}

/// Reads a whole text input: a regular file of at most [`MAX_INPUT_BYTES`], UTF-8; its
/// errors name the place (`FILE:1:1:`, or the first bad byte's).
pub fn read_input(path: &Path) -> Result<String, InputError> {
    let err = |fault| InputError { path: path.to_path_buf(), place: Some((1, 1)), fault };
    let meta = fs::metadata(path).map_err(|e| err(InputFault::Read(e)))?;
    if !meta.is_file() {
        return Err(err(InputFault::NotRegular {
            kind: FileKind::of(&meta),
            expected: "a regular file".into(),
        }));
    }
    if meta.len() > MAX_INPUT_BYTES {
        return Err(err(InputFault::TooLarge { bytes: meta.len() }));
    }
    let bytes = fs::read(path).map_err(|e| err(InputFault::Read(e)))?;
    String::from_utf8(bytes).map_err(|e| {
        let ok = e.utf8_error().valid_up_to();
        let text = String::from_utf8_lossy(&e.as_bytes()[..ok]).into_owned();
        InputError { path: path.to_path_buf(), place: Some(line_col(&text, ok)), fault: InputFault::NotUtf8 }
    })
}

/// Why an output cannot be written. Shown as `WHAT PATH: …`, `WHAT` being the option or
/// role that names the output (none for a positional argument).
#[derive(Debug)]
pub struct OutputError {
    /// The option or role naming the output ("" for none).
    pub what: String,
    /// The output.
    pub path: PathBuf,
    /// Why it cannot be written.
    pub fault: OutputFault,
}

/// Why an output cannot be written.
#[derive(Debug)]
pub enum OutputFault {
    /// `-` a second time.
    StdoutTaken {
        /// The output already writing to standard output.
        other: String,
    },
    /// Ends in `/` or has no file name.
    NamesDirectory,
    /// Exists and is not a regular file.
    NotRegular(FileKind),
    /// The same file as an input.
    IsInput {
        /// The input's role, e.g. "scenario".
        role: String,
    },
    /// The same file as another output.
    IsOutput {
        /// That output's option.
        other: String,
    },
    /// The temporary file could not be created.
    Create(io::Error),
    /// Writing, flushing or renaming failed.
    Write(io::Error),
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.what.is_empty() {
            write!(f, "{} ", self.what)?;
        }
        write!(f, "{}: ", self.path.display())?;
        match &self.fault {
            OutputFault::StdoutTaken { other } => write!(f, "{other} already writes to standard output"),
            OutputFault::NamesDirectory => write!(f, "names a directory; expected a file name"),
            OutputFault::NotRegular(kind) => write!(f, "is {kind}; expected a file to write"),
            OutputFault::IsInput { role } => write!(f, "is also the {role}; choose another output path"),
            OutputFault::IsOutput { other } => write!(f, "is also {other}; choose another output path"),
            OutputFault::Create(e) => write!(f, "cannot create: {e}"),
            OutputFault::Write(e) => write!(f, "cannot write: {e}"),
        }
    }
}

impl std::error::Error for OutputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.fault {
            OutputFault::Create(e) | OutputFault::Write(e) => Some(e),
            _ => None,
        }
    }
}

/// The file `p` names, for comparisons: (device, inode) when it exists, else its canonical
/// directory and name.
fn identity(p: &Path) -> Option<Identity> {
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
/// once), name a directory, or exist as something other than a regular file. Each entry is
/// (option or role, path).
pub fn check_outputs(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> Result<(), OutputError> {
    for (i, (what, p)) in outputs.iter().enumerate() {
        let err = |fault| OutputError { what: what.to_string(), path: p.to_path_buf(), fault };
        if p.as_os_str() == "-" {
            if let Some((other, _)) = outputs[..i].iter().find(|(_, q)| q.as_os_str() == "-") {
                return Err(err(OutputFault::StdoutTaken { other: other.to_string() }));
            }
            continue;
        }
        if p.as_os_str().as_encoded_bytes().ends_with(b"/") || p.file_name().is_none() {
            return Err(err(OutputFault::NamesDirectory));
        }
        if let Ok(m) = fs::metadata(p) {
            if !m.is_file() {
                return Err(err(OutputFault::NotRegular(FileKind::of(&m))));
            }
        }
        let Some(id) = identity(p) else { continue };
        for (role, q) in inputs {
            if identity(q).is_some_and(|j| j == id) {
                return Err(err(OutputFault::IsInput { role: role.to_string() }));
            }
        }
        for (other, q) in &outputs[..i] {
            if q.as_os_str() != "-" && identity(q).is_some_and(|j| j == id) {
                return Err(err(OutputFault::IsOutput { other: other.to_string() }));
            }
        }
    }
    Ok(())
}

/// An output being written: standard output (`-`), or a temporary file renamed over the
/// target by [`Output::commit`] (dropped uncommitted, the temporary file is removed).
pub struct Output {
    what: String,
    inner: Inner,
}

enum Inner {
    Stdout(io::BufWriter<io::Stdout>),
    File { file: io::BufWriter<File>, temp: PathBuf, target: PathBuf, done: bool },
}

impl fmt::Debug for Output {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Output").field("what", &self.what).field("path", &self.path()).finish()
    }
}

impl Output {
    /// Checks `target` ([`check_outputs`] against `inputs`) and creates the temporary file;
    /// `what` names the output in errors. The temporary name ends with the target's name, so
    /// its extension (which e.g. selects an image format) is the same.
    pub fn create(what: &str, target: &Path, inputs: &[(&str, &Path)]) -> Result<Output, OutputError> {
        check_outputs(inputs, &[(what, target)])?;
        if target.as_os_str() == "-" {
            return Ok(Output { what: what.into(), inner: Inner::Stdout(io::BufWriter::new(io::stdout())) });
        }
        let err = |fault| OutputError { what: what.to_string(), path: target.to_path_buf(), fault };
        let name = target.file_name().ok_or_else(|| err(OutputFault::NamesDirectory))?;
        let dir = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let mut temp_name = std::ffi::OsString::from(format!(".tmp-{}-", std::process::id()));
        temp_name.push(name);
        let temp = dir.join(temp_name);
        let _ = fs::remove_file(&temp);
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(&temp)
            .map_err(|e| err(OutputFault::Create(e)))?;
        Ok(Output {
            what: what.into(),
            inner: Inner::File {
                file: io::BufWriter::new(file),
                temp,
                target: target.to_path_buf(),
                done: false,
            },
        })
    }

    /// The temporary file, for a writer that takes a path (`-` for standard output).
    pub fn path(&self) -> &Path {
        match &self.inner {
            Inner::Stdout(_) => Path::new("-"),
            Inner::File { temp, .. } => temp,
        }
    }

    /// Flushes, and renames the temporary file over the target.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let what = self.what.clone();
        match &mut self.inner {
            Inner::Stdout(s) => s.flush().map_err(|e| OutputError {
                what,
                path: PathBuf::from("-"),
                fault: OutputFault::Write(e),
            }),
            Inner::File { file, temp, target, done } => {
                let r = file
                    .flush()
                    .and_then(|()| file.get_ref().sync_all())
                    .and_then(|()| fs::rename(&*temp, &*target));
                r.map_err(|e| OutputError { what, path: target.clone(), fault: OutputFault::Write(e) })?;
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
        if let Inner::File { temp, done: false, .. } = &self.inner {
            let _ = fs::remove_file(temp);
        }
    }
}

/// Writes `bytes` to `target` through an [`Output`] (complete or not at all).
pub fn write_atomic(target: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let mut out = Output::create("", target, &[])?;
    out.write_all(bytes).map_err(|e| OutputError {
        what: String::new(),
        path: target.to_path_buf(),
        fault: OutputFault::Write(e),
    })?;
    out.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hb-files-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn columns_count_characters_and_a_bad_offset_does_not_panic() {
        assert_eq!(line_col("ab\nçd = x", 9), (2, 6));
        assert_eq!(line_col("ç", 1), (1, 1));
        assert_eq!(line_col("a", 99), (1, 2));
    }

    #[test]
    fn inputs_must_be_regular_files() {
        let d = dir("in");
        let e = open_input(&d, "a candump -L log").unwrap_err();
        assert!(matches!(e.fault, InputFault::NotRegular { kind: FileKind::Directory, .. }), "{e}");
        assert_eq!(e.to_string(), format!("{}: is a directory; expected a candump -L log", d.display()));
        let e = open_input(Path::new("/dev/null"), "a log").unwrap_err();
        assert!(matches!(e.fault, InputFault::NotRegular { kind: FileKind::CharDevice, .. }), "{e}");
        let e = open_input(&d.join("missing"), "a log").unwrap_err();
        assert!(e.is_missing() && std::error::Error::source(&e).is_some(), "{e}");
        let e = read_input(&d).unwrap_err();
        assert_eq!(e.to_string(), format!("{}:1:1: is a directory; expected a regular file", d.display()));
        fs::write(d.join("f"), "x").unwrap();
        assert!(open_input(&d.join("f"), "a log").is_ok());
        fs::write(d.join("bad"), b"ok\n\xff").unwrap();
        let e = read_input(&d.join("bad")).unwrap_err();
        assert!(matches!(e.fault, InputFault::NotUtf8) && e.place == Some((2, 1)), "{e}");
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn output_replaces_the_target_only_on_commit() {
        let d = dir("out");
        let target = d.join("out.png");
        fs::write(&target, "old").unwrap();
        let o = Output::create("", &target, &[]).unwrap();
        assert!(o.path().to_string_lossy().ends_with("out.png"));
        fs::write(o.path(), "half").unwrap();
        drop(o);
        assert_eq!(fs::read_to_string(&target).unwrap(), "old", "uncommitted output leaves the target");
        assert_eq!(fs::read_dir(&d).unwrap().count(), 1, "and no temporary file");
        let mut o = Output::create("--csv", &target, &[]).unwrap();
        o.write_all(b"new").unwrap();
        o.commit().unwrap();
        assert_eq!(fs::read_to_string(&target).unwrap(), "new");
        write_atomic(&target, b"newer").unwrap();
        assert_eq!(fs::read_to_string(&target).unwrap(), "newer");
        assert_eq!(fs::read_dir(&d).unwrap().count(), 1);
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn outputs_are_never_an_input_each_other_or_a_directory() {
        let d = dir("check");
        let target = d.join("in.csv");
        fs::write(&target, "x").unwrap();
        let e = Output::create("--out", &target, &[("input", &target)]).unwrap_err();
        assert!(matches!(&e.fault, OutputFault::IsInput { role } if role == "input"), "{e}");
        assert_eq!(
            e.to_string(),
            format!("--out {}: is also the input; choose another output path", target.display())
        );
        let e = check_outputs(&[("scenario", &target)], &[("--csv", &d.join("./in.csv"))]).unwrap_err();
        assert!(matches!(e.fault, OutputFault::IsInput { .. }), "{e}");
        let e = check_outputs(&[], &[("--csv", &d.join("a")), ("--candump", &d.join("a"))]).unwrap_err();
        assert!(matches!(&e.fault, OutputFault::IsOutput { other } if other == "--csv"), "{e}");
        let e = check_outputs(&[], &[("--csv", Path::new("-")), ("--candump", Path::new("-"))]).unwrap_err();
        assert!(matches!(e.fault, OutputFault::StdoutTaken { .. }), "{e}");
        let e = Output::create("", &d, &[]).unwrap_err();
        assert!(matches!(e.fault, OutputFault::NotRegular(FileKind::Directory)), "{e}");
        let e = Output::create("--csv", &d.join("x/"), &[]).unwrap_err();
        assert!(matches!(e.fault, OutputFault::NamesDirectory), "{e}");
        let e = Output::create("", Path::new("/dev/null"), &[]).unwrap_err();
        assert!(matches!(e.fault, OutputFault::NotRegular(FileKind::CharDevice)), "{e}");
        assert!(check_outputs(&[("scenario", &target)], &[("--csv", &d.join("b"))]).is_ok());
        let _ = fs::remove_dir_all(&d);
    }
}
