//! Reading the files a user names (scenes, sequences, OBJ meshes, images, assets, run
//! records). Only regular files are read: opening a FIFO for reading blocks until a writer
//! appears, which may be never, and a directory or a device is never one of these files.
//! `fs::metadata` does not open the file (and follows symlinks), so the check itself can't
//! block.

use std::fs;
use std::io;
use std::path::Path;

/// Fails, without opening it, unless `path` is a regular file (or a symlink to one).
pub(crate) fn check_regular(path: &Path) -> io::Result<()> {
    let t = fs::metadata(path)?.file_type();
    if t.is_file() {
        return Ok(());
    }
    use std::os::unix::fs::FileTypeExt;
    let what = if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_block_device() || t.is_char_device() {
        "a device"
    } else {
        "not a regular file"
    };
    Err(io::Error::new(
        io::ErrorKind::InvalidInput,
        format!("{what}, not a regular file"),
    ))
}

/// `fs::read`, for regular files only.
pub(crate) fn read(path: &Path) -> io::Result<Vec<u8>> {
    check_regular(path)?;
    fs::read(path)
}

/// `fs::read_to_string`, for regular files only.
pub(crate) fn read_to_string(path: &Path) -> io::Result<String> {
    check_regular(path)?;
    fs::read_to_string(path)
}

/// A YAML file (scene, sequence, config) of at most `max_bytes`, checked before it is
/// read, so that a huge file is an error rather than an allocation.
pub(crate) fn read_yaml(path: &Path, max_bytes: u64) -> io::Result<String> {
    check_regular(path)?;
    let len = fs::metadata(path)?.len();
    if len > max_bytes {
        return Err(io::Error::new(
            io::ErrorKind::FileTooLarge,
            format!("the file is {len} bytes; the limit is {max_bytes} (limits.yaml_bytes)"),
        ));
    }
    fs::read_to_string(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_regular_files_are_read_and_a_fifo_does_not_block() {
        let dir = std::env::temp_dir().join(format!("facade-fsread-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        let file = dir.join("a.yaml");
        fs::write(&file, "x").unwrap();
        assert_eq!(read_to_string(&file).unwrap(), "x");
        let fifo = dir.join("fifo.yaml");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo with a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = read(&fifo).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
        assert!(e.to_string().contains("a FIFO"), "{e}");
        assert!(read(&dir).unwrap_err().to_string().contains("a directory"));
        assert_eq!(
            read(&dir.join("missing")).unwrap_err().kind(),
            io::ErrorKind::NotFound
        );
        let _ = fs::remove_dir_all(&dir);
    }
}
