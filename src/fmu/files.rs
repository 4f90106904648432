//! Reading the files a parameter points at (`ParamsFile` now; maps and tables read the same way).
//!
//! A parameter value must never hang the host or exhaust its memory, so a file is read only when
//! it is a regular file of at most [`MAX_FILE_BYTES`]:
//! - the type is checked before opening (`/dev/zero`, a FIFO, a socket, a directory are refused
//!   without being opened);
//! - the file is opened non-blocking (on Unix), so a path that is swapped for a FIFO between the
//!   check and the open still cannot block, and the opened handle is checked again;
//! - at most [`MAX_FILE_BYTES`] + 1 bytes are read, whatever the size the file system claims
//!   (files under `/proc` say 0 and can be longer).
//!
//! Every error names the path and the reason; nothing is read into the model on error.

use std::fs::{File, Metadata};
use std::io::Read;
use std::path::Path;

/// The largest file the FMU reads: 1 MiB (parameter files are a few kB).
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// What kind of file a metadata describes, for messages ("a FIFO (named pipe)").
fn kind(m: &Metadata) -> &'static str {
    let t = m.file_type();
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

fn check(path: &Path, m: &Metadata) -> Result<(), String> {
    if !m.is_file() {
        return Err(format!("{}: is {}, not a regular file", path.display(), kind(m)));
    }
    if m.len() > MAX_FILE_BYTES {
        return Err(too_large(path, m.len()));
    }
    Ok(())
}

fn too_large(path: &Path, len: u64) -> String {
    format!("{}: is larger than the limit of {} bytes (1 MiB): {len} bytes", path.display(), MAX_FILE_BYTES)
}

fn open_nonblocking(path: &Path) -> std::io::Result<File> {
    let mut o = std::fs::OpenOptions::new();
    o.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // O_NONBLOCK: opening a FIFO for reading with no writer returns at once; no effect on
        // reads from a regular file.
        #[cfg(any(target_os = "linux", target_os = "android"))]
        const O_NONBLOCK: i32 = 0o4000;
        #[cfg(not(any(target_os = "linux", target_os = "android")))]
        const O_NONBLOCK: i32 = 0x0004; // macOS and the BSDs
        o.custom_flags(O_NONBLOCK);
    }
    o.open(path)
}

/// The bytes of the regular file at `path`, at most [`MAX_FILE_BYTES`].
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, String> {
    let before = std::fs::metadata(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    check(path, &before)?;
    let f = open_nonblocking(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let after = f.metadata().map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    check(path, &after)?;
    let mut buf = Vec::with_capacity(after.len() as usize);
    f.take(MAX_FILE_BYTES + 1).read_to_end(&mut buf).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    if buf.len() as u64 > MAX_FILE_BYTES {
        return Err(too_large(path, buf.len() as u64));
    }
    Ok(buf)
}

/// The text of the regular file at `path` (UTF-8), at most [`MAX_FILE_BYTES`].
pub fn read_text(path: &Path) -> Result<String, String> {
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes).map_err(|e| {
        format!("{}: is not UTF-8 text (invalid byte at offset {})", path.display(), e.utf8_error().valid_up_to())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("evp-files-{}-{name}", std::process::id()));
        let _ = std::fs::remove_file(&d);
        d
    }

    #[test]
    fn a_small_regular_file_is_read_whole() {
        let p = tmp("ok.toml");
        std::fs::write(&p, "a = 1\n").unwrap();
        assert_eq!(read_text(&p).unwrap(), "a = 1\n");
        std::fs::remove_file(&p).unwrap();
    }

    #[test]
    fn a_file_of_exactly_the_limit_is_read_and_one_byte_more_is_refused() {
        let p = tmp("limit.toml");
        std::fs::write(&p, vec![b'#'; MAX_FILE_BYTES as usize]).unwrap();
        assert_eq!(read_bytes(&p).unwrap().len() as u64, MAX_FILE_BYTES);
        std::fs::write(&p, vec![b'#'; MAX_FILE_BYTES as usize + 1]).unwrap();
        let e = read_bytes(&p).unwrap_err();
        assert!(e.contains("larger than the limit of 1048576 bytes") && e.contains("1048577 bytes"), "{e}");
        std::fs::remove_file(&p).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn devices_and_directories_are_refused_without_reading() {
        let e = read_bytes(Path::new("/dev/zero")).unwrap_err();
        assert_eq!(e, "/dev/zero: is a character device, not a regular file");
        let e = read_bytes(Path::new("/")).unwrap_err();
        assert_eq!(e, "/: is a directory, not a regular file");
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_proc_file_that_claims_size_zero_is_still_bounded() {
        // /proc/self/mem is a "regular" file of size 0 whose read at offset 0 fails (EIO).
        let e = read_bytes(Path::new("/proc/self/mem")).unwrap_err();
        assert!(e.starts_with("/proc/self/mem: cannot read:"), "{e}");
    }

    #[test]
    fn invalid_utf8_is_named_with_its_offset() {
        let p = tmp("bin.toml");
        std::fs::write(&p, b"a = 1\n\xff\xfe").unwrap();
        let e = read_text(&p).unwrap_err();
        assert!(e.ends_with("is not UTF-8 text (invalid byte at offset 6)"), "{e}");
        std::fs::remove_file(&p).unwrap();
    }
}
