//! Files the commands write, written so that nothing is lost.
//!
//! - Before any work, [`check_outputs`] refuses an output that is one of the files the command reads (the
//!   same path, or the same file by device and inode: a hard link, a symbolic link, `a/../a`) and an output
//!   that exists already unless `--force` was given; so a refused run changes no file.
//! - Every output is written as `OUT.partial` beside its destination and renamed onto it when complete
//!   ([`PartialFile`]), so an earlier output stays whole until the new one replaces it, and a reader never
//!   sees a half-written file under the final name. A run that fails, or is interrupted by Ctrl-C, SIGTERM or
//!   SIGHUP ([`remove_partials_then`] from the CLI's signal handler), removes its partial files and leaves every destination as it was.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, ErrorKind, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use crate::Error;

/// Partial files being written, removed by the signal handler. A rename onto a destination holds the lock,
/// so an interrupted run either renamed a complete file or removed its partial one, never half of both.
static PARTIALS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn partials() -> MutexGuard<'static, Vec<PathBuf>> {
    PARTIALS
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Removes a partial file, or a partial bag folder with what it holds.
fn remove(path: &Path) {
    let _ = match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => std::fs::remove_dir_all(path),
        _ => std::fs::remove_file(path),
    };
}

/// Removes every partial file being written, then calls `exit` with their number, the list still locked
/// so that no rename happens after the removal: for a signal handler (the CLI's, on Ctrl-C, SIGTERM or
/// SIGHUP) that ends the process in `exit`.
pub fn remove_partials_then(exit: impl FnOnce(usize)) {
    let partials = partials();
    for path in partials.iter() {
        remove(path);
    }
    exit(partials.len());
}

/// One file (or rosbag2 bag folder) a command writes.
#[derive(Clone, Copy, Debug)]
pub struct Output<'a> {
    /// The option that names it (`-o`, `--summary`, …), for the messages.
    pub option: &'a str,
    /// Where it is written.
    pub path: &'a Path,
    /// A rosbag2 bag: a folder holding `metadata.yaml` and its storage.
    pub bag: bool,
}

impl<'a> Output<'a> {
    /// A plain file (not a bag) at `path`, named by `option` in the messages.
    pub fn file(option: &'a str, path: &'a Path) -> Self {
        Self {
            option,
            path,
            bag: false,
        }
    }
}

/// Refuses an output that is one of `inputs` or another output, and an existing output unless `force`.
/// An existing folder is refused even with `force` unless the output is a bag and the folder is one (it
/// holds `metadata.yaml`): `--force` never replaces somebody's folder.
pub fn check_outputs(inputs: &[&Path], outputs: &[Output], force: bool) -> Result<(), Error> {
    for (i, output) in outputs.iter().enumerate() {
        let Output { option, path, bag } = *output;
        if let Some(input) = inputs.iter().find(|input| same_file(input, path)) {
            return Err(Error::OutputIsInput {
                option: option.to_string(),
                path: path.to_path_buf(),
                input: input.to_path_buf(),
            });
        }
        if let Some(other) = outputs[..i].iter().find(|o| same_file(o.path, path)) {
            return Err(Error::OutputTwice {
                option: option.to_string(),
                path: path.to_path_buf(),
                other: other.option.to_string(),
            });
        }
        if path.is_dir() && !(bag && path.join("metadata.yaml").is_file()) {
            return Err(Error::OutputIsFolder {
                option: option.to_string(),
                path: path.to_path_buf(),
                bag,
            });
        }
        if !force && std::fs::symlink_metadata(path).is_ok() {
            return Err(Error::OutputExists {
                option: option.to_string(),
                path: path.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Whether two paths name one file: the same file by device and inode when both exist, else the same
/// path once the folder holding it is resolved (symbolic links, `..`).
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => resolved(a) == resolved(b),
    }
}

/// `path` with its folder canonicalised where it exists.
fn resolved(path: &Path) -> PathBuf {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    match (parent.canonicalize(), path.file_name()) {
        (Ok(parent), Some(name)) => parent.join(name),
        _ => path.to_path_buf(),
    }
}

/// The path of an output being written, `DESTINATION.partial`: removed when dropped unless it was renamed
/// onto its destination by [`commit`](Self::commit).
pub struct PartialFile {
    partial: PathBuf,
    destination: PathBuf,
    committed: bool,
}

impl PartialFile {
    /// Creates `DESTINATION.partial`. One left by a killed run is replaced only with `force`: it may be
    /// somebody's file.
    pub fn create(destination: &Path, force: bool) -> Result<(Self, File), Error> {
        let partial = partial_path(destination);
        let mut open = OpenOptions::new();
        open.write(true);
        if force {
            open.create(true).truncate(true);
        } else {
            open.create_new(true);
        }
        let file = open
            .open(&partial)
            .map_err(|e| cannot_create(&partial, e))?;
        Ok((Self::registered(partial, destination), file))
    }

    /// Creates the folder `DESTINATION.partial` (for a rosbag2 bag); one left by a killed run is replaced
    /// only with `force`.
    pub fn create_dir(destination: &Path, force: bool) -> Result<Self, Error> {
        let partial = partial_path(destination);
        if force && partial.is_dir() {
            std::fs::remove_dir_all(&partial).map_err(|source| Error::Write {
                path: partial.clone(),
                source,
            })?;
        }
        std::fs::create_dir(&partial).map_err(|e| cannot_create(&partial, e))?;
        Ok(Self::registered(partial, destination))
    }

    /// The guard of a partial file just created. Registered only once it is ours: a file that was there
    /// before is never removed.
    fn registered(partial: PathBuf, destination: &Path) -> Self {
        partials().push(partial.clone());
        Self {
            partial,
            destination: destination.to_path_buf(),
            committed: false,
        }
    }

    /// The partial file being written, `DESTINATION.partial`.
    pub fn path(&self) -> &Path {
        &self.partial
    }

    /// Renames the partial file, complete and flushed by the caller, onto its destination. A bag folder
    /// replaces an earlier bag (checked by [`check_outputs`]) by moving it aside first: a folder cannot be
    /// renamed onto another.
    pub fn commit(mut self) -> Result<(), Error> {
        let mut partials = partials();
        let failed = |source| Error::Write {
            path: self.destination.clone(),
            source,
        };
        let earlier_bag = self.partial.is_dir() && self.destination.is_dir();
        let aside = self.partial.with_extension("replaced");
        if earlier_bag {
            std::fs::rename(&self.destination, &aside).map_err(failed)?;
        }
        std::fs::rename(&self.partial, &self.destination).map_err(failed)?;
        if earlier_bag {
            let _ = std::fs::remove_dir_all(&aside);
        }
        partials.retain(|p| p != &self.partial);
        self.committed = true;
        Ok(())
    }
}

impl Drop for PartialFile {
    fn drop(&mut self) {
        if self.committed {
            return;
        }
        let mut partials = partials();
        remove(&self.partial);
        partials.retain(|p| p != &self.partial);
    }
}

/// `DESTINATION.partial`.
fn partial_path(destination: &Path) -> PathBuf {
    let mut name = destination.as_os_str().to_owned();
    name.push(".partial");
    PathBuf::from(name)
}

fn cannot_create(partial: &Path, source: std::io::Error) -> Error {
    let path = partial.to_path_buf();
    match source.kind() {
        ErrorKind::AlreadyExists => Error::PartialExists { path, source },
        _ => Error::Write { path, source },
    }
}

/// Writes `bytes` to `destination` through its partial file (see [`PartialFile`]).
pub fn write_file(destination: &Path, bytes: &[u8], force: bool) -> Result<(), Error> {
    let (partial, file) = PartialFile::create(destination, force)?;
    let mut out = BufWriter::new(file);
    out.write_all(bytes)
        .and_then(|()| out.flush())
        .map_err(|source| Error::Write {
            path: partial.path().to_path_buf(),
            source,
        })?;
    drop(out);
    partial.commit()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::scratch;

    #[test]
    fn an_output_that_is_an_input_by_any_name_is_refused() {
        let dir = scratch("output-is-input");
        let input = dir.join("log.mcap");
        std::fs::write(&input, b"log").unwrap();
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        let hard = dir.join("hard.mcap");
        let _ = std::fs::remove_file(&hard);
        std::fs::hard_link(&input, &hard).unwrap();
        let soft = dir.join("soft.mcap");
        let _ = std::fs::remove_file(&soft);
        std::os::unix::fs::symlink(&input, &soft).unwrap();
        for output in [
            input.clone(),
            dir.join("sub/../log.mcap"),
            hard.clone(),
            soft.clone(),
        ] {
            for force in [false, true] {
                let e =
                    check_outputs(&[&input], &[Output::file("-o", &output)], force).unwrap_err();
                assert!(
                    matches!(e, Error::OutputIsInput { .. }),
                    "{}: {e}",
                    output.display()
                );
                assert!(e.to_string().contains("is the input"), "{e}");
            }
        }
        let fresh = dir.join("estimates.mcap");
        check_outputs(&[&input], &[Output::file("-o", &fresh)], false).unwrap();
        let both = [
            Output::file("-o", &fresh),
            Output::file("--summary", &fresh),
        ];
        let twice = check_outputs(&[&input], &both, true);
        let twice = twice.unwrap_err();
        assert!(matches!(twice, Error::OutputTwice { .. }));
        assert!(twice.to_string().contains("name the same file"));
        assert!(
            check_outputs(&[&input], &[Output::file("-o", &dir)], true)
                .unwrap_err()
                .to_string()
                .contains("is a folder")
        );
        assert_eq!(std::fs::read(&input).unwrap(), b"log");
    }

    #[test]
    fn an_existing_output_is_replaced_only_with_force_and_only_when_complete() {
        let dir = scratch("existing-output");
        let out = dir.join("episodes.csv");
        std::fs::write(&out, b"earlier").unwrap();
        let summary = [Output::file("--summary", &out)];
        let e = check_outputs(&[], &summary, false).unwrap_err();
        assert!(e.to_string().contains("exists: pass --force"), "{e}");
        check_outputs(&[], &summary, true).unwrap();
        {
            // Dropped before its commit (a failed run): the earlier output stays, the partial goes.
            let (partial, mut file) = PartialFile::create(&out, false).unwrap();
            file.write_all(b"half").unwrap();
            assert!(partial.path().exists());
            assert_eq!(std::fs::read(&out).unwrap(), b"earlier");
        }
        assert!(!dir.join("episodes.csv.partial").exists());
        assert_eq!(std::fs::read(&out).unwrap(), b"earlier");
        write_file(&out, b"new", true).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"new");
        assert!(!dir.join("episodes.csv.partial").exists());
        assert!(!partials().contains(&dir.join("episodes.csv.partial")));
    }

    #[test]
    fn a_partial_file_left_by_a_killed_run_is_replaced_only_with_force() {
        let dir = scratch("stale-partial");
        let out = dir.join("estimates.mcap");
        let stale = dir.join("estimates.mcap.partial");
        std::fs::write(&stale, b"somebody's").unwrap();
        let e = PartialFile::create(&out, false).err().unwrap();
        assert!(matches!(e, Error::PartialExists { .. }), "{e}");
        assert!(e.to_string().contains("left by an interrupted run"), "{e}");
        assert_eq!(std::fs::read(&stale).unwrap(), b"somebody's");
        write_file(&out, b"estimates", true).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"estimates");
        assert!(!stale.exists());
    }

    #[test]
    fn a_bag_replaces_only_an_earlier_bag_and_only_with_force() {
        let dir = scratch("bag-output");
        let folder = dir.join("notes");
        std::fs::create_dir_all(&folder).unwrap();
        std::fs::write(folder.join("mine.txt"), b"keep").unwrap();
        let as_bag = |path| Output {
            option: "-o",
            path,
            bag: true,
        };
        let e = check_outputs(&[], &[as_bag(&folder)], true).unwrap_err();
        assert!(e.to_string().contains("not a rosbag2 bag"), "{e}");
        let bag = dir.join("bag");
        std::fs::create_dir_all(&bag).unwrap();
        std::fs::write(bag.join("metadata.yaml"), b"earlier").unwrap();
        assert!(check_outputs(&[], &[as_bag(&bag)], false).is_err());
        check_outputs(&[], &[as_bag(&bag)], true).unwrap();
        {
            // An unfinished bag goes with what it holds.
            let partial = PartialFile::create_dir(&bag, false).unwrap();
            std::fs::write(partial.path().join("bag_0.mcap"), b"half").unwrap();
        }
        assert!(!dir.join("bag.partial").exists());
        let partial = PartialFile::create_dir(&bag, false).unwrap();
        std::fs::write(partial.path().join("metadata.yaml"), b"new").unwrap();
        partial.commit().unwrap();
        assert_eq!(std::fs::read(bag.join("metadata.yaml")).unwrap(), b"new");
        assert!(!dir.join("bag.partial").exists() && !dir.join("bag.replaced").exists());
        assert_eq!(std::fs::read(folder.join("mine.txt")).unwrap(), b"keep");
    }
}
