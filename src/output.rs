//! Writing the user's files without losing any: an output never replaces an input (by path or
//! by inode), never replaces something that is not a regular file, and is written through a
//! uniquely named temporary file beside it that is renamed over it on success and removed on
//! every error path. Output folders (`generate`, `dataset`) are not written over without
//! `--overwrite`.

use std::collections::BTreeSet;
use std::fs::File;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};

/// What kind of thing `meta` is, for messages.
fn kind(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_fifo() {
            return "a pipe";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    false
}

/// Refuse `out` when it is one of `inputs` (the same path, or the same file under another name)
/// or exists and is not a regular file (a directory, `/dev/full`, a pipe).
pub fn check_output(out: &Path, inputs: &[&Path]) -> Result<()> {
    let Ok(meta) = std::fs::metadata(out) else { return Ok(()) };
    if !meta.is_file() {
        bail!("output {}: it exists and is {}; name a file to write", out.display(), kind(&meta));
    }
    for input in inputs {
        if std::fs::metadata(input).is_ok_and(|m| same_file(&meta, &m)) {
            bail!("output {} is the input {}: an output never replaces an input", out.display(), input.display());
        }
    }
    Ok(())
}

/// Write `path` through a uniquely named temporary file in its folder (`.NAME.XXXXXX.partial`),
/// renamed over `path` when `write` succeeds. On any error the temporary file is removed and
/// `path` is as it was. A crash leaves at most that hidden temporary file, never a truncated
/// `path`.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut File) -> Result<()>) -> Result<()> {
    check_output(path, &[])?;
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".partial")
        .tempfile_in(dir)
        .with_context(|| format!("creating a temporary file in {} for {}", dir.display(), path.display()))?;
    write(tmp.as_file_mut()).with_context(|| format!("writing {}", path.display()))?;
    tmp.as_file().sync_all().ok();
    ordinary_permissions(tmp.path())?;
    tmp.persist(path).map_err(|e| anyhow!(e.error)).with_context(|| format!("renaming into {}", path.display()))?;
    Ok(())
}

/// Give a finished temporary file an ordinary file's permissions (0644) before it is renamed
/// into place: temporary files are created private (0600), and outputs are meant to be shared.
pub fn ordinary_permissions(path: &Path) -> Result<()> {
    #[cfg(unix)]
    std::fs::set_permissions(path, std::os::unix::fs::PermissionsExt::from_mode(0o644))
        .with_context(|| format!("setting the permissions of {}", path.display()))?;
    Ok(())
}

/// An output folder a run fills with its own files: those that `ours` claims (paths relative to
/// the folder: the tool's names for this run, e.g. this shard's scenes).
///
/// It is created when missing. When it already holds files of ours, the run is refused unless
/// `overwrite`: nothing of an earlier run is replaced without asking, and no earlier file is
/// left beside the new index. With `overwrite`, the files of ours this run did not write are
/// removed at the end ([`OutputDir::remove_stale`]), so the folder matches its index. Files that
/// are not ours (the user's notes, another shard's scenes) are never touched.
#[derive(Debug)]
pub struct OutputDir {
    root: PathBuf,
    written: BTreeSet<PathBuf>,
}

impl OutputDir {
    /// Prepare `root` for a run whose files `ours` claims.
    pub fn prepare(root: &Path, ours: impl Fn(&Path) -> bool, overwrite: bool) -> Result<Self> {
        if let Ok(meta) = std::fs::metadata(root) {
            if !meta.is_dir() {
                bail!("--out {}: it exists and is {}, not a folder", root.display(), kind(&meta));
            }
            if !overwrite {
                let mut found = Vec::new();
                walk(root, root, &ours, &mut |rel| found.push(rel.to_path_buf()))?;
                if let Some(first) = found.first() {
                    bail!(
                        "--out {}: it already holds {} file(s) of an earlier run ({}{}); pass --overwrite to replace them (the earlier run's files this run does not write are then removed), or choose another folder",
                        root.display(),
                        found.len(),
                        first.display(),
                        if found.len() > 1 { ", ..." } else { "" }
                    );
                }
            }
        }
        std::fs::create_dir_all(root).with_context(|| format!("creating {}", root.display()))?;
        Ok(Self { root: root.to_path_buf(), written: BTreeSet::new() })
    }

    /// The path of `rel` in the folder, recorded as written by this run (a folder counts whole).
    pub fn path(&mut self, rel: impl Into<PathBuf>) -> PathBuf {
        let rel = rel.into();
        let path = self.root.join(&rel);
        self.written.insert(rel);
        path
    }

    /// Remove the files and folders of `ours` that this run did not write; returns how many.
    pub fn remove_stale(&self, ours: impl Fn(&Path) -> bool) -> Result<usize> {
        let mut stale = Vec::new();
        walk(&self.root, &self.root, &|rel: &Path| ours(rel) && !self.written.contains(rel), &mut |rel| {
            stale.push(rel.to_path_buf())
        })?;
        for rel in &stale {
            let path = self.root.join(rel);
            let gone = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
            gone.with_context(|| format!("removing {}", path.display()))?;
        }
        Ok(stale.len())
    }
}

/// Every entry under `dir` that `pick` claims (relative to `root`), reported to `found`; a
/// claimed folder is reported whole, others are searched.
fn walk(root: &Path, dir: &Path, pick: &dyn Fn(&Path) -> bool, found: &mut dyn FnMut(&Path)) -> Result<()> {
    for entry in std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))? {
        let path = entry?.path();
        let rel = path.strip_prefix(root).unwrap_or(&path);
        if pick(rel) {
            found(rel);
        } else if path.is_dir() {
            walk(root, &path, pick, found)?;
        }
    }
    Ok(())
}

/// Write `text` to `path`, which must not exist yet (through a temporary file beside it, so a
/// failed write leaves nothing).
pub fn write_new_file(path: &std::path::Path, text: &str) -> Result<()> {
    if path.exists() {
        anyhow::bail!("{} exists: not overwritten (remove it or name another file)", path.display());
    }
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
    let mut tmp =
        tempfile::NamedTempFile::new_in(dir).with_context(|| format!("a temporary file in {}", dir.display()))?;
    std::io::Write::write_all(&mut tmp, text.as_bytes())?;
    ordinary_permissions(tmp.path())?;
    tmp.persist_noclobber(path).map_err(|e| e.error).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_never_replace_inputs_or_special_files_and_temporaries_go_away() {
        let dir = tempfile::tempdir().expect("tmp");
        let input = dir.path().join("in.mcap");
        std::fs::write(&input, b"log").expect("write");
        let link = dir.path().join("same.mcap");
        std::fs::hard_link(&input, &link).expect("hard link");
        for out in [&input, &link] {
            let e = check_output(out, &[&input]).expect_err("the input");
            assert!(e.to_string().contains("never replaces an input"), "{e}");
        }
        let e = check_output(dir.path(), &[]).expect_err("a folder");
        assert!(e.to_string().contains("a directory"), "{e}");
        #[cfg(unix)]
        {
            let e = check_output(Path::new("/dev/null"), &[]).expect_err("a device");
            assert!(e.to_string().contains("a device"), "{e}");
        }
        // A failed write leaves the old file and no temporary; an unrelated `.partial` survives.
        let out = dir.path().join("keep.mcap");
        let other = dir.path().join("keep.partial");
        std::fs::write(&out, b"old").expect("write");
        std::fs::write(&other, b"mine").expect("write");
        let e = write_atomic(&out, |f| {
            use std::io::Write;
            f.write_all(b"half")?;
            bail!("disk on fire")
        });
        assert!(e.is_err());
        assert_eq!(std::fs::read(&out).expect("read"), b"old");
        assert_eq!(std::fs::read(&other).expect("read"), b"mine");
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .expect("ls")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into())
            .collect();
        assert_eq!(names.len(), 4, "a temporary file was left: {names:?}");
        write_atomic(&out, |f| Ok(std::io::Write::write_all(f, b"new")?)).expect("write");
        assert_eq!(std::fs::read(&out).expect("read"), b"new");
        // An ordinary file, readable by others (temporary files are created 0600).
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&out).expect("stat").permissions().mode() & 0o777;
            assert_eq!(mode, 0o644, "mode {mode:o}");
        }
    }

    #[test]
    fn a_used_folder_is_refused_unless_overwrite_which_removes_stale_files() {
        let dir = tempfile::tempdir().expect("tmp");
        let root = dir.path().join("out");
        // Ours: scenes of shard 0 of 2 (even indices).
        let ours = |p: &Path| {
            let n = p.to_string_lossy();
            n.strip_prefix("scene_")
                .and_then(|r| r.split('.').next())
                .and_then(|i| i.parse::<usize>().ok())
                .is_some_and(|i| i % 2 == 0)
        };
        let mut first = OutputDir::prepare(&root, ours, false).expect("new folder");
        for i in [0, 2, 4] {
            std::fs::write(first.path(format!("scene_{i}.mcap")), b"x").expect("write");
        }
        std::fs::write(root.join("scene_1.mcap"), b"the other shard's").expect("write");
        std::fs::write(root.join("notes.txt"), b"the user's").expect("write");
        let e = OutputDir::prepare(&root, ours, false).expect_err("used");
        assert!(e.to_string().contains("--overwrite") && e.to_string().contains("3 file"), "{e}");
        // The other shard's files are not ours: no clash for shard 1.
        OutputDir::prepare(&root, |p: &Path| p.to_string_lossy() == "scene_3.mcap", false).expect("shard 1");
        let mut second = OutputDir::prepare(&root, ours, true).expect("overwrite");
        for i in [0, 2] {
            std::fs::write(second.path(format!("scene_{i}.mcap")), b"y").expect("write");
        }
        assert_eq!(second.remove_stale(ours).expect("stale"), 1);
        assert!(!root.join("scene_4.mcap").exists() && root.join("scene_2.mcap").exists());
        assert!(root.join("notes.txt").exists() && root.join("scene_1.mcap").exists(), "removed a file not ours");
        let file = dir.path().join("file");
        std::fs::write(&file, b"x").expect("write");
        assert!(OutputDir::prepare(&file, ours, true).is_err());
    }
}
