//! Reading input files that may be hostile: only regular files (a FIFO
//! would block for ever, `/dev/zero` would fill memory), and at most a given
//! size, checked before and while reading.

use std::io::Read;
use std::path::Path;

/// The largest scenario file read \[bytes\]: far above any real scenario
/// (the presets are under 2 KiB).
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// Reads `path` as UTF-8 text if it is a regular file of at most
/// `max_bytes` bytes.
///
/// # Errors
/// A sentence naming the file and what is wrong with it.
pub fn read_bounded(path: &Path, max_bytes: u64) -> Result<String, String> {
    let shown = path.display();
    // Before opening: opening a FIFO for reading blocks until a writer comes.
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read {shown}: {e}"))?;
    if !meta.is_file() {
        return Err(format!(
            "cannot read {shown}: it is {}, not a regular file",
            kind(&meta)
        ));
    }
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read {shown}: {e}"))?;
    let too_big =
        |n: u64| format!("cannot read {shown}: it has {n} bytes or more; at most {max_bytes} are read");
    if meta.len() > max_bytes {
        return Err(too_big(meta.len()));
    }
    // The file may grow after the check: never read more than the cap.
    let mut bytes = Vec::new();
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read {shown}: {e}"))?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_big(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "cannot read {shown}: it is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        )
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
        assert!(e.contains("a device"), "{e}");
        let e = read_bounded(Path::new("."), 10).unwrap_err();
        assert!(e.contains("a folder"), "{e}");
        let f = std::env::temp_dir().join(format!("fovservo-files-{}", std::process::id()));
        std::fs::write(&f, "0123456789A").unwrap();
        let e = read_bounded(&f, 10).unwrap_err();
        assert!(e.contains("at most 10"), "{e}");
        assert_eq!(read_bounded(&f, 11).unwrap(), "0123456789A");
        let _ = std::fs::remove_file(f);
    }
}
