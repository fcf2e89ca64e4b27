//! OpenEXR slices through the `exr` crate: each slice is a layer with one float32 channel `Y`
//! holding the signed distance (the luminance channel most tools read), top row first.

use super::slice::Slice;
use crate::io::write_atomic;
use crate::{Error, Result};
use exr::prelude::*;
use std::io::Write;
use std::path::Path;

/// One layer read back from an EXR file.
#[derive(Clone, Debug, PartialEq)]
pub struct ExrLayer {
    /// Layer name (none: the single channel `Y`).
    pub name: Option<String>,
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// The `Y` channel, rows top first.
    pub y: Vec<f32>,
}

fn layer(s: &Slice, named: bool) -> Result<Layer<AnyChannels<FlatSamples>>> {
    if s.width == 0 || s.height == 0 || s.data.len() != s.width * s.height {
        return Err(Error::invalid(format!(
            "EXR: slice {} has {} samples for {}x{}",
            s.name(),
            s.data.len(),
            s.width,
            s.height
        )));
    }
    let mut attrs = if named {
        LayerAttributes::named(s.name().as_str())
    } else {
        LayerAttributes::default()
    };
    attrs.comments = Some(Text::from(
        format!(
            "signed distance (negative inside), slice {} across {}, cell {}, by libsdv {}",
            s.index,
            s.axis.name(),
            s.cell,
            env!("CARGO_PKG_VERSION")
        )
        .as_str(),
    ));
    let channel = AnyChannel::new("Y", FlatSamples::F32(s.data.clone()));
    Ok(Layer::new(
        (s.width, s.height),
        attrs,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(vec![channel])),
    ))
}

/// EXR bytes of one slice (one unnamed layer) or of several slices of the same size (one
/// layer each, named like `z042`).
pub fn exr_bytes(slices: &[Slice]) -> Result<Vec<u8>> {
    let first = slices
        .first()
        .ok_or_else(|| Error::invalid("EXR: no slices to write"))?;
    let mut out = std::io::Cursor::new(Vec::new());
    let fail = |e: exr::error::Error| Error::invalid(format!("EXR encoding failed: {e}"));
    if slices.len() == 1 {
        Image::from_layer(layer(first, false)?)
            .write()
            .to_buffered(&mut out)
            .map_err(fail)?;
    } else {
        let mut layers = Vec::with_capacity(slices.len());
        for s in slices {
            if (s.width, s.height) != (first.width, first.height) {
                return Err(Error::invalid(format!(
                    "EXR: slice {} is {}x{} but slice {} is {}x{}",
                    s.name(),
                    s.width,
                    s.height,
                    first.name(),
                    first.width,
                    first.height
                )));
            }
            layers.push(layer(s, true)?);
        }
        let attrs =
            ImageAttributes::new(IntegerBounds::from_dimensions((first.width, first.height)));
        Image::from_layers(attrs, layers)
            .write()
            .to_buffered(&mut out)
            .map_err(fail)?;
    }
    Ok(out.into_inner())
}

/// Writes one slice, or several as one multi-layer file, to `path`.
pub fn write(path: &Path, slices: &[Slice]) -> Result<()> {
    let bytes = exr_bytes(slices).map_err(|e| e.in_file(path.display()))?;
    write_atomic(path, |w: &mut dyn Write| w.write_all(&bytes))
}

/// Reads every layer's `Y` channel from EXR bytes (`name` goes into errors).
pub fn read_bytes(name: &str, bytes: &[u8]) -> Result<Vec<ExrLayer>> {
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(|e| Error::file(name, None, format!("not a readable EXR file: {e}")))?;
    let mut out = Vec::new();
    for (i, l) in image.layer_data.iter().enumerate() {
        let ch = l
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == "Y")
            .ok_or_else(|| Error::file(name, None, format!("layer {i} has no Y channel")))?;
        out.push(ExrLayer {
            name: l.attributes.layer_name.as_ref().map(|t| t.to_string()),
            width: l.size.0,
            height: l.size.1,
            y: ch.sample_data.values_as_f32().collect(),
        });
    }
    Ok(out)
}

/// Reads every layer's `Y` channel from the EXR file at `path`.
pub fn read_file(path: &Path) -> Result<Vec<ExrLayer>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    read_bytes(&path.display().to_string(), &bytes)
}

#[cfg(test)]
mod tests {
    use super::super::slice::Axis;
    use super::*;

    fn ramp(index: usize, w: usize, h: usize) -> Slice {
        Slice {
            axis: Axis::Z,
            index,
            width: w,
            height: h,
            cell: 0.25,
            data: (0..w * h)
                .map(|i| (i as f32 - 7.3) * 0.013 + index as f32 + f32::EPSILON * i as f32)
                .collect(),
        }
    }

    #[test]
    fn one_slice_reads_back_identical() {
        let s = ramp(3, 13, 7);
        let bytes = exr_bytes(std::slice::from_ref(&s)).unwrap();
        let layers = read_bytes("t.exr", &bytes).unwrap();
        assert_eq!(layers.len(), 1);
        assert_eq!((layers[0].width, layers[0].height), (13, 7));
        assert_eq!(
            layers[0].y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            s.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }

    #[test]
    fn several_slices_are_named_layers() {
        let slices: Vec<_> = (0..4).map(|k| ramp(k, 9, 5)).collect();
        let dir = std::env::temp_dir().join(format!("sdv-exr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("all.exr");
        write(&path, &slices).unwrap();
        let layers = read_file(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(layers.len(), 4);
        for (l, s) in layers.iter().zip(&slices) {
            assert_eq!(l.name.as_deref(), Some(s.name().as_str()));
            assert_eq!(l.y, s.data);
        }
        let mut odd = slices.clone();
        odd[2] = ramp(2, 8, 5);
        assert!(exr_bytes(&odd).is_err());
        assert!(exr_bytes(&[]).is_err());
        assert!(read_bytes("junk", b"not an exr").is_err());
    }
}
