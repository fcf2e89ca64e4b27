//! Volume readers on the real volumes in tests/data/volumes (see tests/data/README.md), small
//! made-up files for the other formats and for malformed headers, and the isosurface codec.

use libsdv::field::{self, raw::RawLayout, ScalarField, ScalarType};
use libsdv::surface::{extract_mesh, topology};
use libsdv::Sizing;
use libsdv::{encode_volume, Budget, Decoder, EncodeOptions};
use libsdv::{field_distance, IsoOptions, ZeroSetRule};
use std::io::Write;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/volumes")
        .join(name)
}

fn bytes(name: &str) -> Vec<u8> {
    std::fs::read(data(name)).unwrap()
}

/// A fresh directory for one test's files.
fn tmp(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("libsdv-field-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn gzip(b: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

fn zlib(b: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

fn as_f32(b: &[u8]) -> Vec<f32> {
    b.iter().map(|&v| v as f32).collect()
}

fn err(path: &Path) -> String {
    field::read(path).unwrap_err().to_string()
}

#[test]
fn nrrd_detached_raw_reads_neghip() {
    let f = field::read(&data("neghip_64x64x64_uint8.nhdr")).unwrap();
    assert_eq!(f.dims, [64, 64, 64]);
    assert_eq!(f.scalar, ScalarType::U8);
    assert_eq!(f.spacing, [1.0; 3]);
    assert_eq!(f.data, as_f32(&bytes("neghip_64x64x64_uint8.raw")));
}

#[test]
fn nrrd_attached_gzip_and_detached_gzip_read_the_same_samples() {
    let dir = tmp("nrrd_gz");
    let raw = bytes("neghip_64x64x64_uint8.raw");
    let head = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 64 64 64\n\
                space directions: (2,0,0) (0,2,0) (0,0,0.5)\nspace origin: (1,-2,3)\n\
                encoding: gzip\n";
    let mut attached = format!("{head}\n").into_bytes();
    attached.extend(gzip(&raw));
    std::fs::write(dir.join("a.nrrd"), attached).unwrap();
    std::fs::write(dir.join("b.raw.gz"), gzip(&raw)).unwrap();
    std::fs::write(dir.join("b.nhdr"), format!("{head}data file: b.raw.gz\n")).unwrap();
    for name in ["a.nrrd", "b.nhdr"] {
        let f = field::read(&dir.join(name)).unwrap();
        assert_eq!(f.spacing, [2.0, 2.0, 0.5]);
        assert_eq!(f.origin, [1.0, -2.0, 3.0]);
        assert_eq!(f.data, as_f32(&raw), "{name}");
    }
}

#[test]
fn nrrd_types_endianness_skips_and_ascii() {
    let dir = tmp("nrrd_types");
    // int16 big-endian, 2x2x2, with a byte skip.
    let vals: [i16; 8] = [-3, 0, 1, 500, -32768, 32767, 7, 8];
    let mut body = vec![9u8; 5];
    for v in vals {
        body.extend(v.to_be_bytes());
    }
    let mut file = b"NRRD0005\n# a comment\ntype: short\ndimension: 3\nsizes: 2 2 2\n\
spacings: 0.5 0.5 1\nendian: big\nencoding: raw\nbyte skip: 5\nkey:=value\n\n"
        .to_vec();
    file.extend(&body);
    std::fs::write(dir.join("s.nrrd"), file).unwrap();
    let f = field::read(&dir.join("s.nrrd")).unwrap();
    assert_eq!(f.scalar, ScalarType::I16);
    assert_eq!(f.data, vals.map(|v| v as f32).to_vec());
    // float64 little-endian, data at the end of the file (byte skip -1).
    let dv = [0.25f64, -1.5, 3.0, 4.0, 5.0, 6.0, 7.0, 1e10];
    let mut file = b"NRRD0004\ntype: double\ndimension: 3\nsizes: 2 2 2\nendian: little\n\
encoding: raw\nbyte skip: -1\n\ngarbage"
        .to_vec();
    for v in dv {
        file.extend(v.to_le_bytes());
    }
    std::fs::write(dir.join("d.nrrd"), file).unwrap();
    let f = field::read(&dir.join("d.nrrd")).unwrap();
    assert_eq!(f.scalar, ScalarType::F64);
    assert_eq!(f.data, dv.map(|v| v as f32).to_vec());
    // ASCII.
    std::fs::write(
        dir.join("t.nrrd"),
        "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 1 2\nencoding: ascii\n\n1.5 -2\n3e2 4\n",
    )
    .unwrap();
    let f = field::read(&dir.join("t.nrrd")).unwrap();
    assert_eq!((f.dims, f.data), ([2, 1, 2], vec![1.5, -2.0, 300.0, 4.0]));
}

#[test]
fn metaimage_reads_the_mr_head_raw_and_zlib() {
    let f = field::read(&data("HeadMRVolume.mhd")).unwrap();
    assert_eq!(f.dims, [48, 62, 42]);
    assert_eq!(f.scalar, ScalarType::U8);
    assert_eq!(f.spacing, [4.0; 3]);
    let raw = bytes("HeadMRVolume.raw");
    assert_eq!(f.data, as_f32(&raw));
    // The same as .mhd + .zraw, and as .mha with LOCAL data.
    let dir = tmp("mhd");
    std::fs::write(dir.join("h.zraw"), zlib(&raw)).unwrap();
    std::fs::write(
        dir.join("h.mhd"),
        "ObjectType = Image\nNDims = 3\nDimSize = 48 62 42\nElementSpacing = 4 4 2\n\
         Offset = 1 2 3\nTransformMatrix = 1 0 0 0 1 0 0 0 1\nElementType = MET_UCHAR\n\
         CompressedData = True\nElementDataFile = h.zraw\n",
    )
    .unwrap();
    let z = field::read(&dir.join("h.mhd")).unwrap();
    assert_eq!((z.spacing, z.origin), ([4.0, 4.0, 2.0], [1.0, 2.0, 3.0]));
    assert_eq!(z.data, f.data);
    let mut mha = b"NDims = 3\nDimSize = 2 2 1\nElementType = MET_USHORT\n\
ElementByteOrderMSB = True\nElementDataFile = LOCAL\n"
        .to_vec();
    for v in [1u16, 2, 300, 65535] {
        mha.extend(v.to_be_bytes());
    }
    std::fs::write(dir.join("l.mha"), mha).unwrap();
    let l = field::read(&dir.join("l.mha")).unwrap();
    assert_eq!(l.data, vec![1.0, 2.0, 300.0, 65535.0]);
}

#[test]
fn vtk_reads_iron_protein_binary_and_ascii() {
    let f = field::read(&data("ironProt_68x68x68_uint8.vtk")).unwrap();
    assert_eq!(f.dims, [68, 68, 68]);
    assert_eq!(f.scalar, ScalarType::U8);
    assert_eq!(f.spacing, [1.0; 3]);
    // The data starts at byte 209 (tests/data/README.md).
    let b = bytes("ironProt_68x68x68_uint8.vtk");
    assert_eq!(f.data, as_f32(&b[209..209 + 68 * 68 * 68]));
    let dir = tmp("vtk");
    std::fs::write(
        dir.join("a.vtk"),
        "# vtk DataFile Version 3.0\ntitle\nASCII\nDATASET STRUCTURED_POINTS\n\
         DIMENSIONS 3 2 1\nORIGIN 1 2 3\nSPACING 0.5 0.5 2\nPOINT_DATA 6\n\
         SCALARS density short 1\nLOOKUP_TABLE default\n1 2 3\n-4 5 6\n",
    )
    .unwrap();
    let a = field::read(&dir.join("a.vtk")).unwrap();
    assert_eq!(a.dims, [3, 2, 1]);
    assert_eq!((a.spacing, a.origin), ([0.5, 0.5, 2.0], [1.0, 2.0, 3.0]));
    assert_eq!(a.data, vec![1.0, 2.0, 3.0, -4.0, 5.0, 6.0]);
    let mut bin = b"# vtk DataFile Version 2.0\nt\nBINARY\nDATASET STRUCTURED_POINTS\n\
DIMENSIONS 2 1 1\nSPACING 1 1 1\nORIGIN 0 0 0\nPOINT_DATA 2\nSCALARS s float\nLOOKUP_TABLE default\n"
        .to_vec();
    bin.extend(1.25f32.to_be_bytes());
    bin.extend((-7.0f32).to_be_bytes());
    std::fs::write(dir.join("b.vtk"), bin).unwrap();
    assert_eq!(
        field::read(&dir.join("b.vtk")).unwrap().data,
        vec![1.25, -7.0]
    );
}

/// A NIfTI-1 single file of `dims` with `datatype`, spacing, qform origin and scaling.
fn nifti(
    dims: [i16; 3],
    datatype: i16,
    bitpix: i16,
    body: &[u8],
    big: bool,
    slope: f32,
) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    let put16 = |h: &mut Vec<u8>, o: usize, v: i16| {
        h[o..o + 2].copy_from_slice(&if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        })
    };
    let put32 = |h: &mut Vec<u8>, o: usize, v: f32| {
        h[o..o + 4].copy_from_slice(&if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        })
    };
    let n = if big {
        348i32.to_be_bytes()
    } else {
        348i32.to_le_bytes()
    };
    h[0..4].copy_from_slice(&n);
    for (k, d) in [3, dims[0], dims[1], dims[2], 1, 1, 1, 1]
        .into_iter()
        .enumerate()
    {
        put16(&mut h, 40 + 2 * k, d);
    }
    put16(&mut h, 70, datatype);
    put16(&mut h, 72, bitpix);
    for (k, s) in [1.0, 0.5, 0.75, 2.0].into_iter().enumerate() {
        put32(&mut h, 76 + 4 * k, s);
    }
    put32(&mut h, 108, 352.0);
    put32(&mut h, 112, slope);
    put32(&mut h, 116, if slope != 0.0 { 10.0 } else { 0.0 });
    put16(&mut h, 252, 1);
    put32(&mut h, 268, -5.0);
    put32(&mut h, 272, 6.0);
    put32(&mut h, 276, 7.0);
    h[344..348].copy_from_slice(b"n+1\0");
    h.extend(body);
    h
}

#[test]
fn nifti_single_files_plain_and_gzipped() {
    let dir = tmp("nifti");
    let raw = bytes("neghip_64x64x64_uint8.raw");
    let file = nifti([64, 64, 64], 2, 8, &raw, false, 0.0);
    std::fs::write(dir.join("n.nii"), &file).unwrap();
    std::fs::write(dir.join("n.nii.gz"), gzip(&file)).unwrap();
    for name in ["n.nii", "n.nii.gz"] {
        let f = field::read(&dir.join(name)).unwrap();
        assert_eq!(f.dims, [64, 64, 64]);
        assert_eq!(f.spacing, [0.5, 0.75, 2.0]);
        assert_eq!(f.origin, [-5.0, 6.0, 7.0]);
        assert_eq!(f.data, as_f32(&raw), "{name}");
    }
    // Big-endian int16 with scl_slope 2, scl_inter 10.
    let mut body = Vec::new();
    for v in [-1i16, 0, 1, 1000] {
        body.extend(v.to_be_bytes());
    }
    std::fs::write(dir.join("b.nii"), nifti([2, 2, 1], 4, 16, &body, true, 2.0)).unwrap();
    let f = field::read(&dir.join("b.nii")).unwrap();
    assert_eq!(f.scalar, ScalarType::I16);
    assert_eq!(f.data, vec![8.0, 10.0, 12.0, 2010.0]);
}

#[test]
fn inrimage_float_and_unsigned() {
    let dir = tmp("inr");
    let pad = |mut h: String| {
        while h.len() < 252 {
            h.push('\n');
        }
        h.push_str("##}\n");
        assert_eq!(h.len(), 256);
        h
    };
    let head = pad(String::from(
        "#INRIMAGE-4#{\nXDIM=2\nYDIM=2\nZDIM=2\nVDIM=1\nTYPE=float\nPIXSIZE=32 bits\nCPU=decm\n\
         VX=3.94305\nVY=3.94305\nVZ=3.65079\n",
    ));
    let vals = [0.5f32, 1.0, 2.9, 3.0, 4.0, 5.4288, 0.0, -1.0];
    let mut file = head.clone().into_bytes();
    for v in vals {
        file.extend(v.to_le_bytes());
    }
    std::fs::write(dir.join("s.inr"), &file).unwrap();
    std::fs::write(dir.join("s.inr.gz"), gzip(&file)).unwrap();
    for name in ["s.inr", "s.inr.gz"] {
        let f = field::read(&dir.join(name)).unwrap();
        assert_eq!(f.scalar, ScalarType::F32);
        assert_eq!(f.spacing, [3.94305, 3.94305, 3.65079]);
        assert_eq!(f.data, vals.to_vec(), "{name}");
    }
    let mut file = pad(String::from(
        "#INRIMAGE-4#{\nXDIM=2\nYDIM=2\nZDIM=2\nTYPE=unsigned fixed\nPIXSIZE=16 bits\nCPU=sun\n",
    ))
    .into_bytes();
    for v in [1u16, 2, 3, 4, 5, 6, 7, 65535] {
        file.extend(v.to_be_bytes());
    }
    std::fs::write(dir.join("u.inr"), &file).unwrap();
    let f = field::read(&dir.join("u.inr")).unwrap();
    assert_eq!(f.data[7], 65535.0);
}

#[test]
fn raw_with_layout_from_the_caller() {
    let path = data("neghip_64x64x64_uint8.raw");
    let e = field::read(&path).unwrap_err().to_string();
    assert!(e.contains("--dims"), "{e}");
    let mut layout = RawLayout::new([64, 64, 64], ScalarType::U8);
    layout.spacing = [1.0, 1.0, 2.0];
    let f = field::raw::read(&path, &layout).unwrap();
    assert_eq!(f.data, as_f32(&bytes("neghip_64x64x64_uint8.raw")));
    assert_eq!(f.spacing, [1.0, 1.0, 2.0]);
    // Too few bytes for the layout.
    layout.dims = [64, 64, 65];
    let e = field::raw::read(&path, &layout).unwrap_err().to_string();
    assert!(
        e.contains("neghip_64x64x64_uint8.raw") && e.contains("262144 bytes"),
        "{e}"
    );
}

#[test]
fn malformed_headers_name_the_file_and_the_field() {
    let dir = tmp("malformed");
    let cases: &[(&str, &[u8], &str)] = &[
        ("nosizes.nrrd", b"NRRD0004\ntype: uchar\ndimension: 3\nencoding: raw\n\n", "sizes: missing"),
        ("badtype.nrrd", b"NRRD0004\ntype: quaternion\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n", "type"),
        ("twosizes.nrrd", b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4\nencoding: raw\n\n", "sizes: expected 3 values"),
        ("zero.nrrd", b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 0 4\nencoding: raw\n\n", "sizes"),
        ("huge.nrrd", b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw\n\n", "more than"),
        ("noendian.nrrd", b"NRRD0004\ntype: short\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n\0\0", "endian: missing"),
        ("short.nrrd", b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\nabc", "data has 3 bytes"),
        ("rot.nrrd", b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nspace directions: (1,1,0) (0,1,0) (0,0,1)\nencoding: raw\n\nx", "space directions"),
        ("badgz.nrrd", b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\n\nnot gzip", "compressed data"),
        ("nodim.mhd", b"NDims = 3\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n", "DimSize: missing"),
        ("spacing.mhd", b"NDims = 3\nDimSize = 1 1 1\nElementSpacing = 1 -1 1\nElementType = MET_UCHAR\nElementDataFile = LOCAL\nx", "ElementSpacing"),
        ("missing.mhd", b"NDims = 3\nDimSize = 1 1 1\nElementType = MET_UCHAR\nElementDataFile = nothere.raw\n", "nothere.raw"),
        ("points.vtk", b"# vtk DataFile Version 3.0\nt\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 2 2 2\nPOINT_DATA 9\nSCALARS s unsigned_char\nLOOKUP_TABLE default\n12345678", "POINT_DATA: 9 points"),
        ("grid.vtk", b"# vtk DataFile Version 3.0\nt\nASCII\nDATASET RECTILINEAR_GRID\nDIMENSIONS 1 1 1\nPOINT_DATA 1\nSCALARS s float\n1\n", "DATASET"),
        ("ascii.vtk", b"# vtk DataFile Version 3.0\nt\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 2 1 1\nPOINT_DATA 2\nSCALARS s float\n1 zz\n", "sample 1"),
        ("hdr.nii", &[0u8; 348], "sizeof_hdr"),
        ("cut.nii", &[1u8; 100], "header"),
        ("notype.inr", b"#INRIMAGE-4#{\nXDIM=1\nYDIM=1\nZDIM=1\nPIXSIZE=8 bits\n##}\n", "TYPE: missing"),
    ];
    for (name, content, needle) in cases {
        let path = dir.join(name);
        std::fs::write(&path, content).unwrap();
        let e = err(&path);
        assert!(e.contains(name) && e.contains(needle), "{name}: {e}");
    }
}

/// Encodes the isosurface of `f` at `iso` on its own grid with each zero-set rule, decodes it
/// completely, and checks that the components (and boundary) of the decoded surface are those of
/// the field's own marching-cubes isosurface. Returns the components, the default rule's size,
/// and the PSNR of each rule's full decode against that isosurface (linear, surface).
fn round_trip_components(f: &ScalarField, iso: f64) -> (usize, usize, [f64; 2]) {
    let mc = f.isosurface(iso as f32).unwrap();
    let reference = topology(&mc);
    let mut psnr = [0.0; 2];
    let grid = f.distance_grid(None).unwrap();
    assert_eq!(grid.dims, f.dims);
    let mut size = 0;
    for (r, rule) in [ZeroSetRule::Linear, ZeroSetRule::Surface]
        .into_iter()
        .enumerate()
    {
        let opts = IsoOptions {
            rule,
            ..IsoOptions::new(iso)
        };
        let (vol, stats) = field_distance(f, &grid, &opts).unwrap();
        assert!(stats.zero_set > 0);
        let opts = EncodeOptions::default();
        // Every quantised sample is on its side of the iso value.
        let q = libsdv::internals::wavelet::quantize::quantize(&vol.data, opts.quant * grid.h);
        for (c, &v) in q.iter().zip(&f.data) {
            assert_eq!(*c > 0, v as f64 >= iso, "{rule:?}");
        }
        let (bytes, _) = encode_volume(&vol, &opts).unwrap();
        let dec = Decoder::open(&bytes)
            .unwrap()
            .decode(Budget::All, 0)
            .unwrap();
        let mesh = extract_mesh(&dec.volume);
        let options = libsdv::metric::CompareOptions::default();
        psnr[r] = libsdv::metric::compare(&mc, &mesh, &options).unwrap().psnr;
        let decoded = topology(&mesh);
        assert_eq!(decoded.components, reference.components, "{rule:?}");
        assert_eq!(
            decoded.boundary_edges > 0,
            reference.boundary_edges > 0,
            "{rule:?}"
        );
        size = bytes.len();
    }
    (reference.components, size, psnr)
}

#[test]
fn neghip_isosurface_decodes_with_its_components() {
    let f = field::read(&data("neghip_64x64x64_uint8.nhdr")).unwrap();
    let (components, size, [linear, surface]) = round_trip_components(&f, 150.0);
    assert_eq!(components, 20);
    assert!(size < 64 * 64 * 64 / 4, "{size} bytes");
    // Closest points on the marching-cubes surface put the decoded surface nearer the
    // reference than the linearised ones (`sdv compare`, 200,000 samples: 69.8 against 67.2 dB).
    assert!(
        surface > linear + 1.0,
        "surface {surface} dB, linear {linear} dB"
    );
}

#[test]
fn mr_head_and_iron_protein_isosurfaces_decode_with_their_components() {
    let f = field::read(&data("HeadMRVolume.mhd")).unwrap();
    assert_eq!(round_trip_components(&f, 60.0).0, 146);
    let f = field::read(&data("ironProt_68x68x68_uint8.vtk")).unwrap();
    assert_eq!(round_trip_components(&f, 128.0).0, 25);
}

/// The CT head (64×64×93 int16, spacing 3.2×3.2×1.5) at iso 500 with the default options:
/// cell 3.2 / 4 = 0.8 (253×253×173 samples), so the field's x and y samples are on the grid.
/// The full decode has the 29 components of the field's own marching-cubes isosurface (the
/// earlier default, cell 1.5, kept 16; bench/isosurface_results.md).
#[test]
fn ct_head_isosurface_decodes_with_the_components_of_the_field() {
    let f = field::read(&data("headsq_64x64x93_int16le.nrrd")).unwrap();
    assert_eq!((f.dims, f.scalar), ([64, 64, 93], ScalarType::I16));
    let iso = 500.0;
    let mc = f.isosurface(iso as f32).unwrap();
    let reference = topology(&mc);
    assert_eq!(reference.components, 29);
    let grid = f.distance_grid(None).unwrap();
    assert_eq!((grid.h, grid.dims), (0.8, [253, 253, 173]));
    let (vol, _) = field_distance(&f, &grid, &IsoOptions::new(iso)).unwrap();
    let (bytes, _) = encode_volume(&vol, &EncodeOptions::default()).unwrap();
    let dec = Decoder::open(&bytes)
        .unwrap()
        .decode(Budget::All, 0)
        .unwrap();
    let mesh = extract_mesh(&dec.volume);
    let decoded = topology(&mesh);
    assert_eq!(decoded.components, reference.components);
    assert_eq!(decoded.boundary_edges > 0, reference.boundary_edges > 0);
    let options = libsdv::metric::CompareOptions::default();
    let psnr = libsdv::metric::compare(&mc, &mesh, &options).unwrap().psnr;
    // Draco at 8 quantisation bits gives 65.13 dB on this reference (measured here: 74.5).
    assert!(psnr > 70.0, "{psnr} dB");
}

#[test]
fn anisotropic_field_is_resampled_on_an_isotropic_grid() {
    let mut f = field::read(&data("neghip_64x64x64_uint8.nhdr")).unwrap();
    f.spacing = [1.0, 1.0, 2.0];
    // The default cell divides the largest spacing, 2, into ceil(2 / sqrt(1 / 2)) = 3 cells;
    // cell 1 keeps the field's slices.
    let grid = f.distance_grid(None).unwrap();
    assert_eq!((grid.h, grid.dims), (2.0 / 3.0, [95, 95, 190]));
    let grid = f.distance_grid(Some(Sizing::Cell(1.0))).unwrap();
    assert_eq!((grid.h, grid.dims), (1.0, [64, 64, 127]));
    let a = f.isosurface(150.0).unwrap();
    // Linear with Newton steps, and the marching-cubes surface: (rule, newton, least PSNR).
    for (rule, newton, least) in [
        (ZeroSetRule::Linear, 2, 45.0),
        (ZeroSetRule::Surface, 0, 45.0),
    ] {
        let opts = IsoOptions {
            iso: 150.0,
            newton,
            rule,
        };
        let (vol, _) = field_distance(&f, &grid, &opts).unwrap();
        // Samples on the field's own slices keep the field's side; the surfaces agree closely.
        for k in 0..64 {
            for j in (0..64).step_by(7) {
                for i in 0..64 {
                    let d = vol.get(i, j, 2 * k);
                    assert_eq!(d >= 0.0, f.get(i, j, k) >= 150.0, "{rule:?}");
                }
            }
        }
        let b = extract_mesh(&vol);
        let c =
            libsdv::metric::compare(&a, &b, &libsdv::metric::CompareOptions::default()).unwrap();
        // Resampling and Newton steps move the surface by a fraction of a cell at most.
        eprintln!("{rule:?}: PSNR {}", c.psnr);
        assert!(c.psnr > least, "{rule:?}: PSNR {}", c.psnr);
        let (lo, hi) = a.bounds().unwrap();
        let (lo2, hi2) = b.bounds().unwrap();
        for ax in 0..3 {
            assert!((lo[ax] - lo2[ax]).abs() < 1.0 && (hi[ax] - hi2[ax]).abs() < 1.0);
        }
    }
}

#[test]
fn cli_isosurface_and_encode_a_volume() {
    let dir = tmp("cli");
    let sdv = env!("CARGO_BIN_EXE_sdv");
    let run = |args: &[&str]| {
        let out = std::process::Command::new(sdv).args(args).output().unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).to_string()
                + &String::from_utf8_lossy(&out.stderr),
        )
    };
    let input = data("neghip_64x64x64_uint8.nhdr");
    let reference = dir.join("ref.ply");
    let (ok, text) = run(&[
        "isosurface",
        input.to_str().unwrap(),
        "--iso",
        "150",
        "-o",
        reference.to_str().unwrap(),
    ]);
    assert!(ok, "{text}");
    assert!(text.contains("20 components"), "{text}");
    let out = dir.join("n.sdv");
    let (ok, text) = run(&[
        "encode",
        input.to_str().unwrap(),
        "--iso",
        "150",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{text}");
    assert!(text.contains("grid          64 x 64 x 64"), "{text}");
    let dec = dir.join("d.ply");
    let (ok, text) = run(&["decode", out.to_str().unwrap(), "-o", dec.to_str().unwrap()]);
    assert!(ok, "{text}");
    let (ok, text) = run(&[
        "compare",
        reference.to_str().unwrap(),
        dec.to_str().unwrap(),
        "--samples",
        "20000",
    ]);
    assert!(ok, "{text}");
    // A raw file with its layout on the command line gives the same reference surface.
    let raw = data("neghip_64x64x64_uint8.raw");
    let r2 = dir.join("ref2.ply");
    let (ok, text) = run(&[
        "isosurface",
        raw.to_str().unwrap(),
        "--iso",
        "150",
        "--dims",
        "64,64,64",
        "--type",
        "uint8",
        "-o",
        r2.to_str().unwrap(),
    ]);
    assert!(ok, "{text}");
    assert_eq!(
        std::fs::read(&reference).unwrap(),
        std::fs::read(&r2).unwrap()
    );
    // A volume without --iso, and an iso value outside the field, are clear errors.
    let (ok, text) = run(&[
        "encode",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(!ok && text.contains("--iso"), "{text}");
    let (ok, text) = run(&[
        "encode",
        input.to_str().unwrap(),
        "--iso",
        "300",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(!ok && text.contains("no isosurface"), "{text}");
}
