//! Everything a command leaves behind goes through here:
//!
//! - [`OutDir`]: an output folder written whole. Files go into a fresh
//!   staging folder (random name, created by `tempfile`, removed on every
//!   error path) inside the output folder and are moved into place only when
//!   the whole set is written; a manifest written last names the set, so a
//!   later run removes the previous run's files it does not replace (no
//!   mixed sets). An advisory lock (`fs4`) on `.fovservo.lock` keeps a
//!   second run out while one is writing, with a message naming the holder.
//! - [`print()`] and [`finish()`]: stdout that reports write errors (exit 1) but
//!   stays quiet when the reader has gone (`fovservo … | head`).
//! - [`signals`]: Ctrl-C and SIGTERM ask the run to stop (it writes what is
//!   done and exits 130 or 143); a second one exits at once.

use std::fs::File;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Exit code for invalid scenarios and arguments.
pub const EXIT_INVALID: u8 = 2;

/// Writes `text` to `out`; `Ok(false)` when the reader has gone away.
pub fn write_stdout(out: &mut impl Write, text: &str) -> io::Result<bool> {
    match out.write_all(text.as_bytes()) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(false),
        Err(e) => Err(e),
    }
}

/// Writes `text` to stdout and flushes it. A reader that has gone away (a
/// broken pipe) is not an error: nobody is left to read the rest.
///
/// # Errors
/// Any other write error (a full disk, `>/dev/full`).
pub fn print(text: &str) -> io::Result<()> {
    let mut out = io::stdout().lock();
    match write_stdout(&mut out, text)? {
        true => match out.flush() {
            Err(e) if e.kind() != io::ErrorKind::BrokenPipe => Err(e),
            _ => Ok(()),
        },
        false => Ok(()),
    }
}

/// Prints `text` and returns `code`, or exit 1 with a message when stdout
/// cannot be written.
pub fn finish(text: &str, code: ExitCode) -> ExitCode {
    match print(text) {
        Ok(()) => code,
        Err(e) => fail(format!("cannot write to stdout: {e}"), 1),
    }
}

/// Whether the command was started with stdout closed (`>&-`).
///
/// The Rust runtime reopens a closed descriptor 1 on `/dev/null` before
/// `main` (so that no file opened later takes its number), and every
/// write then "succeeds": output is lost without an error. It opens it
/// read-write, which a shell's `>/dev/null` (write-only) does not, and
/// that is what is checked here (Linux; elsewhere this says no).
pub fn stdout_was_closed() -> bool {
    #[cfg(target_os = "linux")]
    {
        let Ok(target) = std::fs::read_link("/proc/self/fd/1") else {
            return false;
        };
        if target != Path::new("/dev/null") {
            return false;
        }
        let info = std::fs::read_to_string("/proc/self/fdinfo/1").unwrap_or_default();
        let flags = info
            .lines()
            .find_map(|l| l.strip_prefix("flags:"))
            .and_then(|f| u32::from_str_radix(f.trim(), 8).ok());
        // O_ACCMODE = 3, O_RDWR = 2.
        flags.is_some_and(|f| f & 3 == 2)
    }
    #[cfg(not(target_os = "linux"))]
    {
        false
    }
}

/// Prints `error: …` on stderr and returns the exit code.
pub fn fail(message: impl std::fmt::Display, code: u8) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(code)
}

/// The lock file in an output folder.
const LOCK: &str = ".fovservo.lock";
/// The manifest: the files of the last complete run, one name a line.
const MANIFEST: &str = ".fovservo-files";
/// The prefix of staging folders.
const STAGING: &str = ".fovservo-staging-";
/// At most this many bytes of a lock file are read to name its holder.
const HOLDER_BYTES: u64 = 512;

/// Appends `wrote:` and the `written` paths, one a line indented by two
/// spaces, to `text`.
pub fn push_wrote(text: &mut String, written: &[PathBuf]) {
    text.push_str("wrote:\n");
    for w in written {
        text.push_str(&format!("  {}\n", w.display()));
    }
}

/// An output folder being written: files go to [`OutDir::path`] (a private
/// staging folder) and appear in the folder only at [`OutDir::commit`].
/// Dropped without a commit, it removes the staging folder, and the output
/// folder too when this run created it; the previous run's files stay as
/// they were.
pub struct OutDir {
    dir: PathBuf,
    staging: Option<tempfile::TempDir>,
    lock: Option<File>,
    created: bool,
}

impl OutDir {
    /// [`OutDir::create`] on the folder `--out` names, or else on
    /// `fovservo-out/<folder>`.
    ///
    /// # Errors
    /// As [`OutDir::create`].
    pub fn create_or_default(out: Option<&Path>, folder: &str) -> Result<Self, String> {
        match out {
            Some(dir) => Self::create(dir),
            None => Self::create(&Path::new("fovservo-out").join(folder)),
        }
    }

    /// Creates (if need be) and locks `dir`, and a fresh staging folder in it.
    ///
    /// # Errors
    /// A message naming the folder: it is not a folder, cannot be created
    /// or written, or another run holds it (named by its process id and
    /// command line).
    pub fn create(dir: &Path) -> Result<Self, String> {
        let shown = dir.display();
        match std::fs::metadata(dir) {
            Ok(m) if !m.is_dir() => {
                return Err(format!(
                "cannot write to {shown}: it exists and is not a folder; give the output folder another name"
            ))
            }
            _ => {}
        }
        let created = !dir.exists();
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create the output folder {shown}: {e}"))?;
        let mut out = Self {
            dir: dir.to_path_buf(),
            staging: None,
            lock: None,
            created,
        };
        let lock_path = dir.join(LOCK);
        if let Ok(m) = std::fs::symlink_metadata(&lock_path) {
            if !m.is_file() {
                return Err(format!(
                    "{}: is not a regular file (a link or a folder); remove it",
                    lock_path.display()
                ));
            }
        }
        let mut lock = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(|e| format!("cannot write to the output folder {shown}: {e}"))?;
        match fs4::FileExt::try_lock(&lock) {
            Ok(()) => {}
            Err(fs4::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = (&lock).take(HOLDER_BYTES).read_to_string(&mut holder);
                let holder = holder.trim();
                return Err(format!(
                    "{shown} is in use by another fovservo run ({}); wait for it to finish, or write elsewhere with --out",
                    if holder.is_empty() { "process unknown" } else { holder }
                ));
            }
            Err(fs4::TryLockError::Error(e)) => {
                return Err(format!("cannot lock the output folder {shown}: {e}"))
            }
        }
        // Name the holder for a run that finds the folder locked.
        let command: Vec<String> = std::env::args().collect();
        let mut command = command.join(" ");
        if command.len() > 200 {
            let mut cut = 200;
            while !command.is_char_boundary(cut) {
                cut -= 1;
            }
            command.truncate(cut);
            command.push('…');
        }
        let holder = format!("pid {}: {}\n", std::process::id(), command.replace('\n', " "));
        lock.set_len(0)
            .and_then(|_| lock.write_all(holder.as_bytes()))
            .map_err(|e| format!("cannot write to the output folder {shown}: {e}"))?;
        out.lock = Some(lock);
        // Staging folders of runs that were killed: nobody else holds the
        // lock, so they are stale.
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                let stale = e.file_name().to_str().is_some_and(|n| n.starts_with(STAGING))
                    && e.file_type().is_ok_and(|t| t.is_dir());
                if stale {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        let staging = tempfile::Builder::new()
            .prefix(STAGING)
            .tempdir_in(dir)
            .map_err(|e| format!("cannot write to the output folder {shown}: {e}"))?;
        out.staging = Some(staging);
        Ok(out)
    }

    /// Where this run's files go until [`OutDir::commit`].
    pub fn path(&self) -> &Path {
        self.staging
            .as_ref()
            .map_or(self.dir.as_path(), tempfile::TempDir::path)
    }

    /// The output folder itself.
    pub fn final_dir(&self) -> &Path {
        &self.dir
    }

    /// Writes `bytes` as file `name` of this run; its staged path.
    ///
    /// # Errors
    /// A message naming the file.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf, String> {
        let path = self.path().join(name);
        let result = File::create_new(&path).and_then(|mut f| {
            f.write_all(bytes)?;
            f.sync_all()
        });
        result.map_err(|e| format!("{}: {e}", self.dir.join(name).display()))?;
        Ok(path)
    }

    /// Writes each `(name, text)` as [`OutDir::write`] does and adds its
    /// staged path to `written`.
    ///
    /// # Errors
    /// A message naming the first file that could not be written.
    pub fn write_all<'a, T: AsRef<[u8]>>(
        &self,
        files: impl IntoIterator<Item = (&'a str, T)>,
        written: &mut Vec<PathBuf>,
    ) -> Result<(), String> {
        for (name, text) in files {
            written.push(self.write(name, text.as_ref())?);
        }
        Ok(())
    }

    /// Creates file `name` of this run for streaming writes.
    ///
    /// # Errors
    /// A message naming the file.
    pub fn create_file(&self, name: &str) -> Result<File, String> {
        File::create_new(self.path().join(name))
            .map_err(|e| format!("{}: {e}", self.dir.join(name).display()))
    }

    /// [`OutDir::commit`], then a blank line and the files as
    /// [`push_wrote`] lists them after `text`.
    ///
    /// # Errors
    /// As [`OutDir::commit`].
    pub fn commit_listed(self, written: &[PathBuf], text: &mut String) -> Result<(), String> {
        let written = self.commit(written)?;
        text.push('\n');
        push_wrote(text, &written);
        Ok(())
    }

    /// Moves the staged files into the output folder, removes the files of
    /// the previous run that this one did not write, and writes the manifest
    /// last. Returns `written` as final paths.
    ///
    /// # Errors
    /// A message naming the file; the folder then has no manifest (it is
    /// not a complete set).
    pub fn commit(mut self, written: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
        let Some(staging) = self.staging.take() else {
            return Err("the output folder was committed twice".into());
        };
        let shown = self.dir.display().to_string();
        let err = |e: io::Error| format!("cannot move the results into {shown}: {e}");
        let mut names: Vec<String> = Vec::new();
        for e in std::fs::read_dir(staging.path()).map_err(err)? {
            let e = e.map_err(err)?;
            if let Some(n) = e.file_name().to_str() {
                names.push(n.to_string());
            }
        }
        names.sort();
        let manifest = self.dir.join(MANIFEST);
        let previous = read_manifest(&manifest);
        match std::fs::remove_file(&manifest) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(err(e)),
            _ => {}
        }
        for n in &names {
            std::fs::rename(staging.path().join(n), self.dir.join(n))
                .map_err(|e| format!("cannot move {n} into {shown}: {e}"))?;
        }
        for old in previous.iter().filter(|o| !names.contains(o)) {
            let path = self.dir.join(old);
            if std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_file()) {
                let _ = std::fs::remove_file(path);
            }
        }
        let mut list = names.join("\n");
        list.push('\n');
        let mut tmp = tempfile::NamedTempFile::new_in(&self.dir).map_err(err)?;
        tmp.write_all(list.as_bytes()).map_err(err)?;
        tmp.persist(&manifest).map_err(|e| err(e.error))?;
        drop(staging);
        // Committed: the folder stays even if this run created it.
        self.created = false;
        Ok(written
            .iter()
            .map(|p| p.file_name().map_or_else(|| p.clone(), |n| self.dir.join(n)))
            .collect())
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        // The staging folder removes itself (TempDir's drop).
        drop(self.staging.take());
        if self.created {
            // Nothing was committed into a folder this run made: leave no
            // empty folder behind.
            let _ = std::fs::remove_file(self.dir.join(LOCK));
            let _ = std::fs::remove_dir(&self.dir);
        }
        drop(self.lock.take());
    }
}

/// The file names in a manifest: plain names only (never a path, never one
/// of the folder's own bookkeeping files).
fn read_manifest(path: &Path) -> Vec<String> {
    let Ok(m) = std::fs::symlink_metadata(path) else {
        return Vec::new();
    };
    if !m.is_file() || m.len() > 1 << 20 {
        return Vec::new();
    }
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter(|n| {
            !n.is_empty()
                && !n.starts_with(".fovservo")
                && Path::new(n).file_name().and_then(|f| f.to_str()) == Some(n)
                && *n != ".."
        })
        .map(str::to_string)
        .collect()
}

/// Signals: Ctrl-C and SIGTERM set [`fovservo_sim::interrupt`]'s flag, which
/// the closed loops check every step and the sweeps between chunks; a second
/// one exits at once. SIGXFSZ (a file-size limit) turns into a write error.
pub mod signals {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::sync::Once;

    static SIGNAL: AtomicUsize = AtomicUsize::new(0);
    static IGNORED: AtomicBool = AtomicBool::new(false);

    /// Makes SIGXFSZ non-fatal, so that a write past a file-size limit
    /// fails with an error the command reports (and cleans up after),
    /// instead of killing the process mid-file.
    pub fn survive_file_size_limit() {
        #[cfg(unix)]
        {
            let _ = signal_hook::flag::register(signal_hook::consts::SIGXFSZ, &IGNORED);
        }
    }

    /// Routes Ctrl-C and SIGTERM to the stop flag (once a process).
    /// Commands that write what they have done on a stop call this; others
    /// keep the default (the signal ends them; their staging folder is
    /// removed by the next run into the same folder).
    pub fn stop_on_interrupt() {
        static INSTALL: Once = Once::new();
        INSTALL.call_once(|| {
            let flag = fovservo_sim::interrupt::flag();
            for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                // The shutdown goes first: it fires on a signal that finds
                // the flag set already, i.e. the second one.
                let _ = signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, flag);
                let _ = signal_hook::flag::register_usize(sig, &SIGNAL, sig as usize);
                let _ = signal_hook::flag::register(sig, flag);
            }
        });
    }

    /// The exit code of a run stopped by a signal (128 + its number), if one
    /// came.
    pub fn exit_code() -> Option<u8> {
        match SIGNAL.load(Ordering::SeqCst) {
            0 if fovservo_sim::interrupt::requested() => Some(130),
            0 => None,
            s => u8::try_from(128 + s).ok(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("fovservo-outdir-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_failed_run_leaves_the_previous_set_and_no_debris() {
        let d = scratch("failed");
        let o = OutDir::create(&d).unwrap();
        let a = o.write("a.txt", b"1").unwrap();
        let b = o.write("b.txt", b"1").unwrap();
        o.commit(&[a, b]).unwrap();
        let o = OutDir::create(&d).unwrap();
        o.write("a.txt", b"2").unwrap();
        drop(o);
        assert_eq!(std::fs::read_to_string(d.join("a.txt")).unwrap(), "1");
        let names: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert!(!names.iter().any(|n| n.starts_with(STAGING)), "{names:?}");
        // The next complete run replaces the set: b.txt goes.
        let o = OutDir::create(&d).unwrap();
        let a = o.write("a.txt", b"3").unwrap();
        let w = o.commit(&[a]).unwrap();
        assert_eq!(w, vec![d.join("a.txt")]);
        assert!(!d.join("b.txt").exists());
        assert_eq!(std::fs::read_to_string(d.join("a.txt")).unwrap(), "3");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_held_folder_is_refused_with_its_holder() {
        let d = scratch("held");
        let o = OutDir::create(&d).unwrap();
        let e = OutDir::create(&d).err().unwrap();
        assert!(
            e.contains("in use by another fovservo run") && e.contains("pid"),
            "{e}"
        );
        drop(o);
        assert!(
            !d.exists(),
            "a folder this run made and never filled stays behind"
        );
    }

    #[test]
    fn a_manifest_cannot_remove_files_outside_the_folder() {
        let d = scratch("manifest");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(MANIFEST), "../outside\n/etc/passwd\n.fovservo.lock\nok\n").unwrap();
        assert_eq!(read_manifest(&d.join(MANIFEST)), vec!["ok".to_string()]);
        let _ = std::fs::remove_dir_all(&d);
    }
}
