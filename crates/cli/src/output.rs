//! Checks on `-o` before anything is loaded or written: an output never
//! overwrites an input, and its name says what it holds. And the one way
//! the binary prints a line to stderr that other processes share.

use std::path::Path;

use anyhow::{bail, Result};

/// Refuses `output` when it is (or, through symlinks and hard links, resolves
/// to) any file the load of `input` reads, or an existing file inside an
/// input folder; and, unless `force`, when its extension is not `ext` (an
/// existing device or FIFO such as `/dev/null` needs no extension).
pub fn check_output(output: &Path, input: Option<&Path>, ext: &str, force: bool) -> Result<()> {
    if let Some(input) = input {
        for f in brickcast_io::inputs::files_read_by(input) {
            if clashes(output, &f) {
                bail!(
                    "-o {} would overwrite the input {}: choose another output name",
                    output.display(),
                    f.display()
                );
            }
        }
    }
    let special = std::fs::metadata(output).is_ok_and(|m| !m.is_file() && !m.is_dir());
    let matches = output.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext));
    if !matches && !special && !force {
        bail!(
            "-o {}: the output is a .{ext} file but its name does not end in .{ext} (use --force to write it anyway)",
            output.display()
        );
    }
    Ok(())
}

/// Checks `--frames-dir DIR` and makes it when missing: not an existing
/// file, not an input or inside an input folder.
pub fn check_output_dir(dir: &Path, input: Option<&Path>) -> Result<()> {
    let existed = dir.exists();
    if existed && !dir.is_dir() {
        bail!("--frames-dir {}: exists and is not a folder", dir.display());
    }
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("--frames-dir {}: cannot make the folder: {e}", dir.display()))?;
    // Checked once the folder exists, so that its real path can be compared.
    if let Some(input) = input.filter(|i| clashes(dir, i)) {
        if !existed {
            let _ = std::fs::remove_dir(dir);
        }
        bail!(
            "--frames-dir {} is (inside) the input {}: choose another folder",
            dir.display(),
            input.display()
        );
    }
    Ok(())
}

/// Whether writing `output` would change `input` (the same file, or a file
/// inside the folder `input`).
fn clashes(output: &Path, input: &Path) -> bool {
    let (Ok(out), Ok(inp)) = (std::fs::canonicalize(output), std::fs::canonicalize(input)) else {
        return false; // a new output file is nobody's input
    };
    if inp.is_dir() {
        return out.starts_with(&inp);
    }
    out == inp || same_inode(&out, &inp)
}

#[cfg(unix)]
fn same_inode(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(a), Ok(b)) => (a.dev(), a.ino()) == (b.dev(), b.ino()),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_inode(_: &Path, _: &Path) -> bool {
    false
}

/// Prints `line` and a newline to stderr in one write(2), atomic on a pipe
/// up to PIPE_BUF: under mpirun every rank shares stderr, and `eprintln!`
/// writes its pieces separately, so lines of different ranks would cut
/// into each other.
pub fn eprint_line(line: &str) {
    let line = format!("{line}\n");
    let _ = std::io::Write::write_all(&mut std::io::stderr().lock(), line.as_bytes());
}
