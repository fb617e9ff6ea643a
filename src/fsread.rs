//! Reading the files a user names (scenes, sequences, OBJ meshes, images, assets, run
//! records). Only regular files are read: opening a FIFO for reading blocks until a writer
//! appears, which may be never, and a directory or a device is never one of these files.
//! `fs::metadata` does not open the file (and follows symlinks), so the check itself can't
//! block.

use crate::error::{FileLoc, InputError};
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

/// Why a YAML file could not be read as text.
#[derive(Debug)]
pub(crate) enum YamlReadError {
    /// The system refused, or the file is not a regular one or is over the size limit.
    Io(io::Error),
    /// Bytes that are not UTF-8, at a place in the file.
    NotUtf8(InputError),
}

/// A YAML file (scene, sequence, config) of at most `max_bytes`, checked before it is
/// read, so that a huge file is an error rather than an allocation. Bytes that are not
/// UTF-8 are an error at the line and column of the first of them.
pub(crate) fn read_yaml(path: &Path, max_bytes: u64) -> Result<String, YamlReadError> {
    check_regular(path).map_err(YamlReadError::Io)?;
    let len = fs::metadata(path).map_err(YamlReadError::Io)?.len();
    if len > max_bytes {
        return Err(YamlReadError::Io(io::Error::new(
            io::ErrorKind::FileTooLarge,
            format!("the file is {len} bytes; the limit is {max_bytes} (limits.yaml_bytes)"),
        )));
    }
    let bytes = fs::read(path).map_err(YamlReadError::Io)?;
    String::from_utf8(bytes).map_err(|e| {
        let good = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = good.iter().filter(|&&b| b == b'\n').count() as u64 + 1;
        let line_start = good.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        // Columns count characters, as the YAML parser's do.
        let column = String::from_utf8_lossy(&good[line_start..]).chars().count() as u64 + 1;
        YamlReadError::NotUtf8(InputError::new(
            FileLoc::new(path, line, column),
            format!(
                "byte {:#04x} (at offset {}) is not UTF-8: YAML files must be UTF-8 text",
                e.as_bytes()[good.len()],
                good.len()
            ),
        ))
    })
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

    #[test]
    fn bytes_that_are_not_utf8_are_an_error_at_their_place() {
        let dir = std::env::temp_dir().join(format!("facade-fsread-utf8-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        let file = dir.join("a.yaml");
        fs::write(&file, b"a: 1\nb: \xc3\xa9\xff\n").unwrap();
        let Err(YamlReadError::NotUtf8(e)) = read_yaml(&file, 1 << 20) else {
            panic!("expected an error")
        };
        assert_eq!((e.loc.line, e.loc.column), (2, 5), "{e}");
        assert!(e.message.contains("0xff"), "{e}");
        fs::write(&file, "a: \u{e9}\n").unwrap();
        assert_eq!(read_yaml(&file, 1 << 20).unwrap(), "a: \u{e9}\n");
        let _ = fs::remove_dir_all(&dir);
    }
}
