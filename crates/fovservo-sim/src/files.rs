//! Reading input files that may be hostile: only regular files (a FIFO
//! would block for ever, `/dev/zero` would fill memory), and at most a given
//! size, checked before and while reading.

use std::io::Read;
use std::path::{Path, PathBuf};

/// The largest scenario file read \[bytes\]: far above any real scenario
/// (the presets are under 2 KiB).
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// Why an input file was not read.
#[derive(Debug)]
pub enum FileError {
    /// The file could not be opened or read.
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// Not a regular file (a folder, a FIFO, a device, a socket).
    NotRegular {
        /// The file.
        path: PathBuf,
        /// What it is instead, in words.
        kind: &'static str,
    },
    /// Larger than the cap.
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size, or the bytes read before the cap was passed.
        bytes: u64,
        /// The cap \[bytes\].
        max_bytes: u64,
    },
    /// Not UTF-8 text.
    NotUtf8 {
        /// The file.
        path: PathBuf,
        /// The offset of the first invalid byte.
        offset: usize,
    },
}

impl std::fmt::Display for FileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FileError::Io { path, source } => write!(f, "cannot read {}: {source}", path.display()),
            FileError::NotRegular { path, kind } => {
                write!(
                    f,
                    "cannot read {}: it is {kind}, not a regular file",
                    path.display()
                )
            }
            FileError::TooLarge {
                path,
                bytes,
                max_bytes,
            } => write!(
                f,
                "cannot read {}: it has {bytes} bytes or more; at most {max_bytes} are read",
                path.display()
            ),
            FileError::NotUtf8 { path, offset } => write!(
                f,
                "cannot read {}: it is not UTF-8 text (invalid byte at offset {offset})",
                path.display()
            ),
        }
    }
}

impl std::error::Error for FileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            FileError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Reads `path` as UTF-8 text if it is a regular file of at most
/// `max_bytes` bytes.
///
/// # Errors
/// A [`FileError`] naming the file and what is wrong with it.
pub fn read_bounded(path: &Path, max_bytes: u64) -> Result<String, FileError> {
    let io = |source| FileError::Io {
        path: path.to_path_buf(),
        source,
    };
    // Before opening: opening a FIFO for reading blocks until a writer comes.
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(FileError::NotRegular {
            path: path.to_path_buf(),
            kind: kind(&meta),
        });
    }
    let file = std::fs::File::open(path).map_err(io)?;
    let too_large = |bytes: u64| FileError::TooLarge {
        path: path.to_path_buf(),
        bytes,
        max_bytes,
    };
    if meta.len() > max_bytes {
        return Err(too_large(meta.len()));
    }
    // The file may grow after the check: never read more than the cap.
    let mut bytes = Vec::new();
    file.take(max_bytes + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_large(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| FileError::NotUtf8 {
        path: path.to_path_buf(),
        offset: e.utf8_error().valid_up_to(),
    })
}

fn kind(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_fifo() {
            return "a named pipe (FIFO)";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if meta.is_dir() {
        "a folder"
    } else {
        "not a regular file"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_folders_and_big_files_are_refused() {
        let e = read_bounded(Path::new("/dev/zero"), 10).unwrap_err();
        assert!(matches!(e, FileError::NotRegular { kind: "a device", .. }), "{e}");
        let e = read_bounded(Path::new("."), 10).unwrap_err();
        assert!(
            e.to_string().contains("it is a folder, not a regular file"),
            "{e}"
        );
        let f = std::env::temp_dir().join(format!("fovservo-files-{}", std::process::id()));
        std::fs::write(&f, "0123456789A").unwrap();
        let e = read_bounded(&f, 10).unwrap_err();
        assert!(
            matches!(
                e,
                FileError::TooLarge {
                    bytes: 11,
                    max_bytes: 10,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("at most 10"), "{e}");
        assert_eq!(read_bounded(&f, 11).unwrap(), "0123456789A");
        let _ = std::fs::remove_file(f);
    }
}
