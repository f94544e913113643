//! File output that never leaves half a file behind: write to a temporary file in the same folder,
//! flush, then rename over the target. A crash or an error mid-write leaves the old file (or none).
//!
//! The rules every output of `lfo` follows:
//! - The folder an output goes into must exist: `lfo` creates the file (or the output folder) it is
//!   told to write, never the folders above it ([`check_output`] says which one is missing).
//! - A command with several outputs prepares them all ([`stage`]) and renames them into place only
//!   when every one is ready ([`commit_all`]): a failure leaves none of them.
//! - New files get the permissions the user's umask gives (`0644` under umask `022`); a replaced file
//!   keeps its mode.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The folder a file path lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Checks that `path` can be an output: its folder exists and is a folder, and `path` itself is not
/// a folder. Errors name `path` and the folder to blame.
pub fn check_output(path: &Path) -> Result<()> {
    let dir = parent_dir(path);
    if !dir.exists() {
        return Err(Error::in_file(
            path.display(),
            format!("directory {} does not exist", dir.display()),
        ));
    }
    if !dir.is_dir() {
        return Err(Error::in_file(
            path.display(),
            format!("{} is not a directory", dir.display()),
        ));
    }
    if path.is_dir() {
        return Err(Error::in_file(
            path.display(),
            "is a directory: expected a file name",
        ));
    }
    Ok(())
}

/// Checks that `dir` can be an output folder: it is one, or it is missing and its parent exists
/// (see the rules above).
pub fn check_output_dir(dir: &Path) -> Result<()> {
    if dir.is_dir() {
        return Ok(());
    }
    if dir.exists() {
        return Err(Error::in_file(
            dir.display(),
            "exists and is not a directory: expected an output folder",
        ));
    }
    let parent = parent_dir(dir);
    if !parent.is_dir() {
        return Err(Error::in_file(
            dir.display(),
            format!("directory {} does not exist", parent.display()),
        ));
    }
    Ok(())
}

/// Creates the output folder `dir` if it is missing (its parent must exist); returns whether it
/// was created, so that a failed command can remove it again.
pub fn create_output_dir(dir: &Path) -> Result<bool> {
    check_output_dir(dir)?;
    if dir.is_dir() {
        return Ok(false);
    }
    std::fs::create_dir(dir).map_err(|e| Error::io(dir, e))?;
    Ok(true)
}

/// The path `path` names once its folder is resolved (symbolic links, `..`), to tell whether two
/// paths are the same file; the file itself need not exist.
pub fn resolved(path: &Path) -> Result<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Ok(p);
    }
    let dir = parent_dir(path)
        .canonicalize()
        .map_err(|e| Error::io(path, e))?;
    Ok(match path.file_name() {
        Some(name) => dir.join(name),
        None => dir,
    })
}

/// An output written to a temporary file beside its target, waiting for [`Staged::commit`]. Dropped
/// without a commit, it leaves nothing behind.
#[derive(Debug)]
pub struct Staged {
    target: PathBuf,
    tmp: tempfile::NamedTempFile,
}

impl Staged {
    /// The file this output will become.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Renames the output into place.
    pub fn commit(self) -> Result<()> {
        let Staged { target, tmp } = self;
        tmp.persist(&target)
            .map_err(|e| Error::io(&target, e.error))?;
        Ok(())
    }
}

/// Writes the bytes that `fill` produces to a temporary file beside `path`, flushed to disk, with the
/// permissions `path` will have; nothing is visible at `path` until [`Staged::commit`].
pub fn stage<F>(path: &Path, fill: F) -> Result<Staged>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    check_output(path)?;
    let mut builder = tempfile::Builder::new();
    builder.prefix(".lfo-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // The mode is filtered by the umask when the file is created, as for any new file.
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let dir = parent_dir(path);
    let tmp = builder.tempfile_in(dir).map_err(|e| {
        Error::in_file(
            path.display(),
            format!(
                "cannot create a file in {}: {}",
                dir.display(),
                without_temp_path(e)
            ),
        )
    })?;
    if let Ok(existing) = std::fs::metadata(path) {
        tmp.as_file()
            .set_permissions(existing.permissions())
            .map_err(|e| Error::io(path, e))?;
    }
    let mut out = BufWriter::with_capacity(1 << 16, tmp);
    fill(&mut out)?;
    let tmp = out
        .into_inner()
        .map_err(|e| Error::io(path, e.into_error()))?;
    tmp.as_file().sync_all().map_err(|e| Error::io(path, e))?;
    Ok(Staged {
        target: path.to_owned(),
        tmp,
    })
}

/// A `tempfile` error's message without the temporary file's name, which the user never chose:
/// `tempfile` appends ` at path "..."` to the OS error and keeps no other way to reach it.
fn without_temp_path(e: std::io::Error) -> String {
    let message = e.to_string();
    match message.rsplit_once(" at path ") {
        Some((cause, _)) => cause.to_owned(),
        None => message,
    }
}

/// Renames every staged output into place.
pub fn commit_all(outputs: Vec<Staged>) -> Result<()> {
    outputs.into_iter().try_for_each(Staged::commit)
}

/// Writes `path` atomically with the bytes that `fill` produces.
pub fn write_atomic<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    stage(path, fill)?.commit()
}

/// Opens a file for reading, naming it in the error.
pub fn open(path: &Path) -> Result<File> {
    File::open(path).map_err(|e| Error::io(path, e))
}

/// Reads a whole (small) file as text, naming it in the error.
pub fn read_to_string(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        Error::in_file(
            path.display(),
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// Maps an I/O error while writing to our error type.
pub fn write_err(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |e| Error::io(path, e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.csv");
        let r = write_atomic(&target, |w| {
            w.write_all(b"half").map_err(write_err(&target))?;
            Err(Error::Invalid("stop".into()))
        });
        assert!(r.is_err());
        assert!(!target.exists());
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "temp file left behind"
        );
    }

    #[test]
    fn successful_write_replaces_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.txt");
        std::fs::write(&target, "old").unwrap();
        write_atomic(&target, |w| w.write_all(b"new").map_err(write_err(&target))).unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
    }

    #[test]
    fn a_missing_folder_is_named_not_the_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("nodir").join("sub").join("t.csv");
        let e = write_atomic(&target, |_| Ok(())).unwrap_err().to_string();
        let expected = format!(
            "{}: directory {} does not exist",
            target.display(),
            dir.path().join("nodir").join("sub").display()
        );
        assert_eq!(e, expected);
        let e = create_output_dir(&dir.path().join("nodir").join("out")).unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        assert!(create_output_dir(&dir.path().join("out")).unwrap());
        assert!(!create_output_dir(&dir.path().join("out")).unwrap());
    }

    #[test]
    fn staged_outputs_appear_only_on_commit() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        let first = stage(&a, |w| w.write_all(b"a").map_err(write_err(&a))).unwrap();
        assert!(!a.exists());
        // The second output fails: dropping the first leaves nothing.
        let second = stage(&b, |_| Err(Error::Invalid("stop".into())));
        assert!(second.is_err());
        drop(first);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        let both = vec![
            stage(&a, |w| w.write_all(b"a").map_err(write_err(&a))).unwrap(),
            stage(&b, |w| w.write_all(b"b").map_err(write_err(&b))).unwrap(),
        ];
        commit_all(both).unwrap();
        assert_eq!(std::fs::read(&b).unwrap(), b"b");
    }

    #[cfg(unix)]
    #[test]
    fn new_files_get_the_umask_and_replaced_files_keep_their_mode() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        // A file made the ordinary way shows what the umask gives.
        let probe = dir.path().join("probe");
        File::create(&probe).unwrap();
        let target = dir.path().join("out.txt");
        write_atomic(&target, |w| w.write_all(b"x").map_err(write_err(&target))).unwrap();
        assert_eq!(mode(&target), mode(&probe));
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o640)).unwrap();
        write_atomic(&target, |w| w.write_all(b"y").map_err(write_err(&target))).unwrap();
        assert_eq!(mode(&target), 0o640);
    }
}
