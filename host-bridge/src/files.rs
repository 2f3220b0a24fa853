//! Input and output files. Inputs must be regular files (a directory or a FIFO would make a
//! reader spin or block). Outputs are written to a temporary file next to the target and
//! renamed over it only when complete, so a failed run leaves no half-written file.

use std::fs::{File, Metadata};
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};

fn kind(meta: &Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Opens an input file, refusing anything but a regular file (checked before opening, so a
/// FIFO cannot block the open, and again on the opened file).
pub fn open_input(path: &Path, expected: &str) -> Result<File, String> {
    let named = |m: String| format!("{}: {m}", path.display());
    let meta = std::fs::metadata(path).map_err(|e| named(e.to_string()))?;
    let refuse = |m: &Metadata| named(format!("is {}; expected {expected}", kind(m)));
    if !meta.is_file() {
        return Err(refuse(&meta));
    }
    let f = File::open(path).map_err(|e| named(e.to_string()))?;
    let meta = f.metadata().map_err(|e| named(e.to_string()))?;
    if !meta.is_file() {
        return Err(refuse(&meta));
    }
    Ok(f)
}

/// A file being written: everything goes to [`Output::path`], a temporary file in the
/// target's directory; [`Output::commit`] renames it over the target. Dropped uncommitted,
/// the temporary file is removed.
#[derive(Debug)]
pub struct Output {
    target: PathBuf,
    temp: PathBuf,
    committed: bool,
}

impl Output {
    /// Checks `target` (absent or a regular file, not one of `inputs`) and creates the
    /// temporary file. The temporary name ends with the target's name, so its extension
    /// (which e.g. selects the image format) is the same.
    pub fn new(target: &Path, inputs: &[&Path]) -> Result<Self, String> {
        let named = |m: String| format!("{}: {m}", target.display());
        let name = target.file_name().ok_or_else(|| named("expected a file name to write".into()))?;
        if let Ok(meta) = std::fs::metadata(target) {
            if !meta.is_file() {
                return Err(named(format!("is {}; expected a file to write", kind(&meta))));
            }
            for input in inputs {
                if std::fs::metadata(input).is_ok_and(|m| m.dev() == meta.dev() && m.ino() == meta.ino()) {
                    return Err(named("is also the input; choose another output path".into()));
                }
            }
        }
        let dir = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let mut temp_name = std::ffi::OsString::from(format!(".tmp-{}-", std::process::id()));
        temp_name.push(name);
        let temp = dir.join(temp_name);
        let _ = std::fs::remove_file(&temp);
        File::options().write(true).create_new(true).open(&temp).map_err(|e| named(e.to_string()))?;
        Ok(Self { target: target.to_path_buf(), temp, committed: false })
    }

    /// Where to write.
    pub fn path(&self) -> &Path {
        &self.temp
    }

    /// Renames the finished temporary file over the target.
    pub fn commit(mut self) -> Result<(), String> {
        std::fs::rename(&self.temp, &self.target).map_err(|e| format!("{}: {e}", self.target.display()))?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for Output {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Writes `bytes` to `target` through an [`Output`].
pub fn write_atomic(target: &Path, bytes: &[u8]) -> Result<(), String> {
    let out = Output::new(target, &[])?;
    std::fs::write(out.path(), bytes).map_err(|e| format!("{}: {e}", target.display()))?;
    out.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hb-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn inputs_must_be_regular_files() {
        let d = dir("in");
        let e = open_input(&d, "a candump -L log").unwrap_err();
        assert!(e.ends_with("is a directory; expected a candump -L log"), "{e}");
        let e = open_input(Path::new("/dev/null"), "a log").unwrap_err();
        assert!(e.contains("is a character device"), "{e}");
        assert!(open_input(&d.join("missing"), "a log").unwrap_err().contains("No such file"));
        std::fs::write(d.join("f"), "x").unwrap();
        assert!(open_input(&d.join("f"), "a log").is_ok());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn output_replaces_the_target_only_on_commit() {
        let d = dir("out");
        let target = d.join("out.png");
        std::fs::write(&target, "old").unwrap();
        let o = Output::new(&target, &[]).unwrap();
        assert!(o.path().to_string_lossy().ends_with("out.png"));
        std::fs::write(o.path(), "half").unwrap();
        drop(o);
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old", "uncommitted output leaves the target");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "and no temporary file");
        write_atomic(&target, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);

        let e = Output::new(&target, &[&target]).unwrap_err();
        assert!(e.contains("is also the input"), "{e}");
        let e = Output::new(&d, &[]).unwrap_err();
        assert!(e.contains("is a directory"), "{e}");
        assert!(Output::new(Path::new("/dev/null"), &[]).unwrap_err().contains("character device"));
        let _ = std::fs::remove_dir_all(&d);
    }
}
