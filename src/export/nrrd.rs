//! NRRD output of a distance volume: a text header, then raw little-endian float32 samples,
//! x fastest. ParaView, 3D Slicer and teem read it.

use crate::io::write_atomic;
use crate::{Result, Volume};
use std::io::Write;
use std::path::Path;

/// The NRRD header for `vol` (attached data, raw encoding, world-space axes).
pub fn header(vol: &Volume<f32>) -> String {
    let g = &vol.grid;
    let [nx, ny, nz] = g.dims;
    format!(
        "NRRD0004\n\
         # signed distance (negative inside), written by libsdv {}\n\
         type: float\n\
         dimension: 3\n\
         space: right-anterior-superior\n\
         sizes: {nx} {ny} {nz}\n\
         space directions: ({h},0,0) (0,{h},0) (0,0,{h})\n\
         space origin: ({},{},{})\n\
         kinds: domain domain domain\n\
         endian: little\n\
         encoding: raw\n\n",
        env!("CARGO_PKG_VERSION"),
        g.origin[0],
        g.origin[1],
        g.origin[2],
        h = g.h,
    )
}

/// Writes `vol` to `path` as NRRD.
pub fn write(path: &Path, vol: &Volume<f32>) -> Result<()> {
    write_atomic(path, |w: &mut dyn Write| {
        w.write_all(header(vol).as_bytes())?;
        let mut buf = Vec::with_capacity(4 * 4096);
        for chunk in vol.data.chunks(4096) {
            buf.clear();
            for v in chunk {
                buf.extend_from_slice(&v.to_le_bytes());
            }
            w.write_all(&buf)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Grid;

    #[test]
    fn header_and_payload_size() {
        let grid = Grid {
            origin: [1.0, 2.0, 3.0],
            h: 0.5,
            dims: [3, 4, 5],
        };
        let vol = Volume::filled(grid, 1.5f32);
        let dir = std::env::temp_dir().join(format!("sdv-nrrd-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("v.nrrd");
        write(&path, &vol).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let head = header(&vol);
        assert!(head.contains("sizes: 3 4 5"));
        assert_eq!(bytes.len(), head.len() + 4 * 60);
        assert_eq!(&bytes[head.len()..head.len() + 4], &1.5f32.to_le_bytes());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
