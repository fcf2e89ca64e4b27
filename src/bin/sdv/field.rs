//! `sdv field`: a field's own samples in a box, as NRRD, so that anyone can compare a decoded
//! box with the field's isosurface there using their own tools.

use super::common::*;
use super::isosurface::{print_field, FieldArgs};
use libsdv::field::procedural;
use libsdv::field::ScalarField;

/// Write a field's samples (all, or those in a box) as NRRD (float32).
#[derive(clap::Args)]
pub(crate) struct FieldCmdArgs {
    /// A volume file, or a procedural field (procedural:mixing:WxHxD[:seed=N]).
    pub(crate) input: PathBuf,
    /// The closed box x0,y0,z0,x1,y1,z1 in the field's coordinates (a procedural field's are
    /// sample indices): the samples at origin + i·spacing inside it. Default: every sample.
    #[arg(long = "box", value_parser = parse_box, allow_hyphen_values = true)]
    pub(crate) bbox: Option<[f64; 6]>,
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    #[command(flatten)]
    pub(crate) field: FieldArgs,
}

fn parse_box(text: &str) -> std::result::Result<[f64; 6], String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|t| {
            let t = t.trim();
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("'{t}' is not a finite number"))
        })
        .collect::<std::result::Result<_, _>>()?;
    <[f64; 6]>::try_from(v).map_err(|_| format!("'{text}': give six numbers, x0,y0,z0,x1,y1,z1"))
}

/// The first and last sample index along each axis of the samples inside `b`, or an error
/// naming the axis whose range holds no sample or leaves the field.
fn sample_range(
    b: &[f64; 6],
    dims: [usize; 3],
    spacing: [f64; 3],
    origin: [f64; 3],
    name: &Path,
) -> Result<([usize; 3], [usize; 3])> {
    let (mut lo, mut size) = ([0usize; 3], [0usize; 3]);
    for a in 0..3 {
        let axis = ["x", "y", "z"][a];
        let (x0, x1) = (b[a], b[a + 3]);
        let last = origin[a] + spacing[a] * (dims[a] - 1) as f64;
        let fail = |what: String| {
            Error::invalid(format!(
                "--box: {axis} from {x0} to {x1} {what} (the field's samples run from {} to {last})",
                origin[a]
            ))
            .in_file(name.display())
        };
        if x1 < x0 {
            return Err(fail("is empty: the end is below the start".into()));
        }
        // A tolerance of 1e-9 cells, so that a box given at sample coordinates holds them.
        let first = ((x0 - origin[a]) / spacing[a] - 1e-9).ceil();
        let end = ((x1 - origin[a]) / spacing[a] + 1e-9).floor();
        if first < 0.0 || end > (dims[a] - 1) as f64 {
            return Err(fail("reaches outside the field".into()));
        }
        if end < first {
            return Err(fail("holds no sample".into()));
        }
        lo[a] = first as usize;
        size[a] = (end - first) as usize + 1;
    }
    Ok((lo, size))
}

pub(crate) fn run(args: FieldCmdArgs) -> Result<()> {
    let text = args.input.display().to_string();
    let t = Instant::now();
    let window = if procedural::is_procedural(&text) {
        let m = procedural::parse(&text)?;
        let [w, h, d] = m.dims();
        println!(
            "procedural    mixing {w} x {h} x {d}, seed {}, wavelengths {:?}",
            m.seed(),
            m.wavelengths()
        );
        let (lo, size) = match &args.bbox {
            Some(b) => sample_range(b, m.dims(), [1.0; 3], [0.0; 3], &args.input)?,
            None => ([0; 3], m.dims()),
        };
        let v = stage("filling", || m.fill(lo, size))?;
        ScalarField {
            dims: size,
            spacing: [1.0; 3],
            origin: lo.map(|c| c as f64),
            scalar: libsdv::field::ScalarType::F32,
            data: v.data,
        }
    } else {
        let f = args.field.read(&args.input)?;
        print_field(&f);
        match &args.bbox {
            Some(b) => {
                let (lo, size) = sample_range(b, f.dims, f.spacing, f.origin, &args.input)?;
                cut(&f, lo, size)
            }
            None => f,
        }
    };
    let secs = t.elapsed().as_secs_f64();
    let n = window.data.len();
    let [nx, ny, nz] = window.dims;
    let lo = window.origin;
    let hi = window.bounds().1;
    println!(
        "box           {nx} x {ny} x {nz} samples, {lo:?} .. {hi:?}, {n} samples in {secs:.3} s ({:.1} Msamples/s)",
        n as f64 / secs.max(1e-9) / 1e6
    );
    if let Some((a, b)) = window.range() {
        println!("values        {a} .. {b}");
    }
    write_nrrd(&args.output, &window, &text)?;
    println!("wrote         {}", args.output.display());
    Ok(())
}

/// The samples of `f` in the box of `size` samples from sample `lo`.
fn cut(f: &ScalarField, lo: [usize; 3], size: [usize; 3]) -> ScalarField {
    let mut data = Vec::with_capacity(size[0] * size[1] * size[2]);
    for k in lo[2]..lo[2] + size[2] {
        for j in lo[1]..lo[1] + size[1] {
            let start = f.index(lo[0], j, k);
            data.extend_from_slice(&f.data[start..start + size[0]]);
        }
    }
    ScalarField {
        dims: size,
        spacing: f.spacing,
        origin: [0, 1, 2].map(|a| f.origin[a] + f.spacing[a] * lo[a] as f64),
        scalar: f.scalar,
        data,
    }
}

/// Writes `f` as NRRD: a text header (float, raw, little-endian, axis-aligned spacing and the
/// origin), then the samples x fastest.
fn write_nrrd(path: &Path, f: &ScalarField, source: &str) -> Result<()> {
    let [nx, ny, nz] = f.dims;
    let [sx, sy, sz] = f.spacing;
    let [ox, oy, oz] = f.origin;
    // One line of comment: a name with a line break would end it.
    let source: String = source.chars().filter(|c| !c.is_control()).collect();
    let header = format!(
        "NRRD0004\n\
         # samples of {source}, written by libsdv {}\n\
         type: float\n\
         dimension: 3\n\
         space: right-anterior-superior\n\
         sizes: {nx} {ny} {nz}\n\
         space directions: ({sx},0,0) (0,{sy},0) (0,0,{sz})\n\
         space origin: ({ox},{oy},{oz})\n\
         kinds: domain domain domain\n\
         endian: little\n\
         encoding: raw\n\n",
        env!("CARGO_PKG_VERSION"),
    );
    libsdv::write_atomic(path, |w| {
        w.write_all(header.as_bytes())?;
        let mut buf = Vec::with_capacity(4 * 4096);
        for chunk in f.data.chunks(4096) {
            buf.clear();
            for v in chunk {
                buf.extend_from_slice(&v.to_le_bytes());
            }
            w.write_all(&buf)?;
        }
        Ok(())
    })
}
