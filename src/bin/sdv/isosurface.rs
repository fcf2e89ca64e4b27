//! `sdv isosurface`, and the volume-file arguments shared with `sdv encode --iso`.

use super::common::*;
use libsdv::field::{self, raw::RawLayout, ScalarField, ScalarType};

/// How to read a scalar volume; the layout flags are for headerless `.raw` files only.
#[derive(clap::Args)]
pub(crate) struct FieldArgs {
    /// Raw files: samples along x, y, z (x fastest), as NX,NY,NZ.
    #[arg(long, value_parser = parse_dims)]
    pub(crate) dims: Option<[usize; 3]>,
    /// Raw files: sample type (int8, uint8, int16, uint16, int32, uint32, int64, uint64,
    /// float32, float64).
    #[arg(long = "type", value_parser = parse_type)]
    pub(crate) scalar: Option<ScalarType>,
    /// Raw files: byte order.
    #[arg(long, value_enum, default_value_t = EndianArg::Little)]
    pub(crate) endian: EndianArg,
    /// Raw files: sample spacing SX,SY,SZ.
    #[arg(long, value_parser = parse_triple)]
    pub(crate) spacing: Option<[f64; 3]>,
    /// Raw files: position of the first sample X,Y,Z.
    #[arg(long, value_parser = parse_triple)]
    pub(crate) origin: Option<[f64; 3]>,
    /// Raw files: bytes to skip before the first sample.
    #[arg(long, default_value_t = 0)]
    pub(crate) skip: usize,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum EndianArg {
    Little,
    Big,
}

fn parse_dims(text: &str) -> std::result::Result<[usize; 3], String> {
    let v: Vec<usize> = text
        .split(|c: char| c == ',' || c == 'x' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<usize>()
                .map_err(|_| format!("'{t}' is not a count"))
        })
        .collect::<std::result::Result<_, _>>()?;
    <[usize; 3]>::try_from(v).map_err(|_| format!("'{text}': give three counts, NX,NY,NZ"))
}

fn parse_triple(text: &str) -> std::result::Result<[f64; 3], String> {
    let v: Vec<f64> = text
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| format!("'{t}' is not a number"))
        })
        .collect::<std::result::Result<_, _>>()?;
    <[f64; 3]>::try_from(v).map_err(|_| format!("'{text}': give three numbers, X,Y,Z"))
}

fn parse_type(text: &str) -> std::result::Result<ScalarType, String> {
    ScalarType::parse(text)
        .ok_or_else(|| format!("'{text}' is not a sample type (int8 … uint64, float32, float64)"))
}

impl FieldArgs {
    /// Reads the field: by its header, or with the raw layout when `--dims` is given.
    pub(crate) fn read(&self, path: &Path) -> Result<ScalarField> {
        stage(&format!("reading {}", path.display()), || match self.dims {
            Some(_) if field::procedural::is_procedural(&path.display().to_string()) => Err(
                Error::invalid("a procedural field takes no raw layout (--dims, --type)")
                    .in_file(path.display()),
            ),
            Some(dims) => {
                let scalar = self.scalar.ok_or_else(|| {
                    Error::invalid(format!("{}: --dims needs --type", path.display()))
                })?;
                let mut layout = RawLayout::new(dims, scalar);
                layout.big_endian = matches!(self.endian, EndianArg::Big);
                layout.spacing = self.spacing.unwrap_or([1.0; 3]);
                layout.origin = self.origin.unwrap_or([0.0; 3]);
                layout.skip = self.skip;
                field::raw::read(path, &layout)
            }
            None => field::read(path),
        })
    }
}

/// Prints a field's layout and value range.
pub(crate) fn print_field(f: &ScalarField) {
    let [nx, ny, nz] = f.dims;
    let range = f
        .range()
        .map(|(lo, hi)| format!("{lo} .. {hi}"))
        .unwrap_or_else(|| "no finite values".into());
    println!(
        "field         {nx} x {ny} x {nz} {}, spacing {:?}, origin {:?}, values {range}",
        f.scalar.name(),
        f.spacing,
        f.origin
    );
}

/// Marching cubes of a scalar field itself: the reference isosurface for `sdv compare`.
#[derive(clap::Args)]
pub(crate) struct IsosurfaceArgs {
    pub(crate) input: PathBuf,
    /// The iso value (below it is inside).
    #[arg(long)]
    pub(crate) iso: f32,
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    #[command(flatten)]
    pub(crate) field: FieldArgs,
}

pub(crate) fn run(args: IsosurfaceArgs) -> Result<()> {
    let f = args.field.read(&args.input)?;
    print_field(&f);
    let t = Instant::now();
    let m =
        stage("marching cubes", || f.isosurface(args.iso)).map_err(|e| named(&args.input, e))?;
    let topo = surface::topology(&m);
    println!(
        "surface       {:.3} s, {} vertices, {} triangles, {} components",
        t.elapsed().as_secs_f64(),
        m.positions.len(),
        m.triangles.len(),
        topo.components
    );
    mesh::write(&args.output, &m)?;
    println!("wrote         {}", args.output.display());
    Ok(())
}
