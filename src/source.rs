//! One way to read a `.sdv` file's bytes, wherever they are: memory, a file, or a caller's
//! callback (a range request, a C reader). Every reader of the format takes its bytes through
//! [`ByteSource::read_at`], so that a reader that needs only part of a file (a header, a
//! region) asks only for that part.
//!
//! ```
//! use libsdv::ByteSource;
//! let bytes = vec![1u8, 2, 3, 4];
//! let mut buf = [0u8; 3];
//! assert_eq!(bytes.read_at(2, &mut buf).unwrap(), 2);
//! assert_eq!(&buf[..2], &[3, 4]);
//! ```

use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// Bytes that can be read at any offset.
///
/// `read_at` fills as much of `buf` as there are bytes from `offset` on and returns how many
/// it filled: fewer than `buf.len()` (0 at or past the end) only where the source ends. A
/// source whose length is not known (a stream still arriving, a callback) returns `None`
/// from `len`; readers then find the end by a short read.
pub trait ByteSource {
    /// The total length in bytes, when known.
    fn len(&self) -> Option<u64>;

    /// Reads bytes from `offset` into `buf`; returns how many (short only at the end).
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> Result<usize>;

    /// The whole source as one slice, when it is in memory (readers then borrow instead of
    /// copying). `None` by default.
    fn as_bytes(&self) -> Option<&[u8]> {
        None
    }

    /// True when the source is known to be empty.
    fn is_empty(&self) -> bool {
        self.len() == Some(0)
    }
}

/// The bytes of `src` from `offset` to `offset + len`, fewer where the source ends.
pub fn read_range(src: &dyn ByteSource, offset: u64, len: usize) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    buf.try_reserve_exact(len).map_err(|_| {
        Error::TooLarge(format!(
            "cannot allocate {len} bytes to read at offset {offset}"
        ))
    })?;
    buf.resize(len, 0);
    let mut have = 0;
    while have < len {
        let n = src.read_at(offset + have as u64, &mut buf[have..])?;
        if n == 0 {
            break;
        }
        if n > len - have {
            return Err(Error::invalid(format!(
                "byte source returned {n} bytes for a read of {} at offset {}",
                len - have,
                offset + have as u64
            )));
        }
        have += n;
    }
    buf.truncate(have);
    Ok(buf)
}

impl ByteSource for [u8] {
    fn len(&self) -> Option<u64> {
        Some(<[u8]>::len(self) as u64)
    }
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> Result<usize> {
        let start = usize::try_from(offset)
            .unwrap_or(usize::MAX)
            .min(<[u8]>::len(self));
        let n = buf.len().min(<[u8]>::len(self) - start);
        buf[..n].copy_from_slice(&self[start..start + n]);
        Ok(n)
    }
    fn as_bytes(&self) -> Option<&[u8]> {
        Some(self)
    }
}

impl ByteSource for &[u8] {
    fn len(&self) -> Option<u64> {
        ByteSource::len(*self)
    }
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> Result<usize> {
        ByteSource::read_at(*self, offset, buf)
    }
    fn as_bytes(&self) -> Option<&[u8]> {
        Some(self)
    }
}

impl ByteSource for Vec<u8> {
    fn len(&self) -> Option<u64> {
        Some(self.as_slice().len() as u64)
    }
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> Result<usize> {
        self.as_slice().read_at(offset, buf)
    }
    fn as_bytes(&self) -> Option<&[u8]> {
        Some(self)
    }
}

/// An open file, read with positional reads (`pread` on unix; seek and read elsewhere, under
/// a lock), named in error messages by its path.
#[derive(Debug)]
pub struct FileSource {
    #[cfg(unix)]
    file: std::fs::File,
    #[cfg(not(unix))]
    file: std::sync::Mutex<std::fs::File>,
    path: PathBuf,
    len: u64,
}

impl FileSource {
    /// Opens `path` for reading.
    pub fn open(path: impl AsRef<Path>) -> Result<FileSource> {
        let path = path.as_ref();
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        FileSource::new(file, path)
    }

    /// Reads `file`, naming it `path` in errors.
    pub fn new(file: std::fs::File, path: impl Into<PathBuf>) -> Result<FileSource> {
        let path = path.into();
        let len = file.metadata().map_err(|e| Error::io(&path, e))?.len();
        Ok(FileSource {
            #[cfg(unix)]
            file,
            #[cfg(not(unix))]
            file: std::sync::Mutex::new(file),
            path,
            len,
        })
    }

    /// The path errors name.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl ByteSource for FileSource {
    /// The length when the file was opened.
    fn len(&self) -> Option<u64> {
        Some(self.len)
    }

    fn read_at(&self, offset: u64, buf: &mut [u8]) -> Result<usize> {
        let mut have = 0;
        while have < buf.len() {
            let at = offset + have as u64;
            #[cfg(unix)]
            let r = std::os::unix::fs::FileExt::read_at(&self.file, &mut buf[have..], at);
            #[cfg(not(unix))]
            let r = {
                use std::io::{Read, Seek, SeekFrom};
                let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
                f.seek(SeekFrom::Start(at))
                    .and_then(|_| f.read(&mut buf[have..]))
            };
            match r {
                Ok(0) => break,
                Ok(n) => have += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(Error::io(&self.path, e)),
            }
        }
        Ok(have)
    }
}

/// A caller's reader: `read(offset, buf)` fills `buf` from `offset` as [`ByteSource::read_at`]
/// does, for a source of `len` bytes (`None` when not known). How a C caller or a range
/// request serves bytes.
pub struct CallbackSource<F> {
    len: Option<u64>,
    read: F,
}

impl<F: Fn(u64, &mut [u8]) -> Result<usize>> CallbackSource<F> {
    /// A source of `len` bytes (or of unknown length) read by `read`.
    pub fn new(len: Option<u64>, read: F) -> CallbackSource<F> {
        CallbackSource { len, read }
    }
}

impl<F: Fn(u64, &mut [u8]) -> Result<usize>> ByteSource for CallbackSource<F> {
    fn len(&self) -> Option<u64> {
        self.len
    }
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> Result<usize> {
        let want = buf.len();
        let n = (self.read)(offset, buf)?;
        if n > want {
            return Err(Error::invalid(format!(
                "byte source callback returned {n} bytes for a read of {want} at offset {offset}"
            )));
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_files_and_callbacks_read_the_same() {
        let bytes: Vec<u8> = (0..=255u8).cycle().take(5000).collect();
        let dir = std::env::temp_dir().join(format!("sdv-source-{}", std::process::id()));
        std::fs::write(&dir, &bytes).unwrap();
        let file = FileSource::open(&dir).unwrap();
        let cb = CallbackSource::new(None, |off, buf: &mut [u8]| {
            bytes.as_slice().read_at(off, buf)
        });
        let sources: [&dyn ByteSource; 3] = [&bytes, &file, &cb];
        for s in sources {
            assert_eq!(read_range(s, 0, 5000).unwrap(), bytes);
            assert_eq!(read_range(s, 4990, 100).unwrap(), &bytes[4990..]);
            assert!(read_range(s, 6000, 10).unwrap().is_empty());
        }
        assert_eq!(file.len(), Some(5000));
        std::fs::remove_file(&dir).unwrap();
        let missing = FileSource::open(dir.join("missing")).unwrap_err();
        assert!(matches!(missing, Error::Io { .. }), "{missing}");
    }

    #[test]
    fn a_callback_that_overfills_is_an_error() {
        let cb = CallbackSource::new(Some(10), |_, buf: &mut [u8]| Ok(buf.len() + 1));
        assert!(read_range(&cb, 0, 4).is_err());
    }
}
