//! `sdv progressive`: a contact sheet like the paper's Fig. 7.

use super::common::*;
use super::render::{decode_mesh, parse_size_or_all, SizeSpec, ViewArgs};
use libsdv::export::render::{self, Camera};
use libsdv::export::{font, Canvas};

/// A contact sheet: the same view of the surface decoded from several prefix sizes, each
/// labelled with its bytes (and PSNR against --original).
#[derive(clap::Args)]
pub(crate) struct ProgressiveArgs {
    /// The .sdv file.
    pub(crate) input: PathBuf,
    /// The PNG to write.
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    /// The original mesh: each picture is labelled with its PSNR against it.
    #[arg(long)]
    pub(crate) original: Option<PathBuf>,
    /// Prefix sizes (units as for --size, or `all`); default: 1/48, 1/16 and 1/4 of the file,
    /// and all of it.
    #[arg(long, value_parser = parse_size_or_all, value_delimiter = ',')]
    pub(crate) bytes: Vec<SizeSpec>,
    /// Pictures per row (default: one row of up to five, else two rows, at most five wide).
    #[arg(long)]
    pub(crate) columns: Option<usize>,
    /// Resolution level: 0 is full, each level halves the grid.
    #[arg(long, default_value_t = 0)]
    pub(crate) level: usize,
    /// Surface samples per mesh for the PSNR.
    #[arg(long, default_value_t = 100_000)]
    pub(crate) samples: usize,
    #[command(flatten)]
    pub(crate) view: ViewArgs,
}

/// `8 KB`, `30.5 KB`, `1.2 MB`, or bytes below 1000.
fn size_label(bytes: usize) -> String {
    let b = bytes as f64;
    if b >= 1e6 {
        format!("{:.2} MB", b / 1e6)
    } else if b >= 1e4 {
        format!("{:.1} KB", b / 1e3)
    } else if b >= 1e3 {
        format!("{:.2} KB", b / 1e3)
    } else {
        format!("{bytes} bytes")
    }
}

pub(crate) fn run(args: ProgressiveArgs) -> Result<()> {
    let ProgressiveArgs {
        input,
        output,
        original,
        bytes,
        columns,
        level,
        samples,
        view,
    } = args;
    let file = read_file(&input)?;
    let d = Decoder::open(&file).map_err(|e| named(&input, e))?;
    let specs: Vec<Budget> = if bytes.is_empty() {
        let total = file.len();
        let floor = d.payload_offset() + 1;
        let mut v: Vec<Budget> = [48usize, 16, 4]
            .iter()
            .map(|k| total / k)
            .filter(|&b| b > floor)
            .map(Budget::Bytes)
            .collect();
        v.push(Budget::All);
        v
    } else {
        bytes.iter().map(|s| s.budget).collect()
    };
    let orig = original.as_deref().map(read_mesh).transpose()?;
    let (tw, th) = view.size.unwrap_or((480, 400));
    let n = specs.len();
    let cols = columns
        .unwrap_or(if n <= 5 { n } else { n.div_ceil(2).min(5) })
        .clamp(1, n.max(1));
    let rows = specs.len().div_ceil(cols);
    let opts = view.options()?;
    let v = view.view(d.up())?;

    // Decode every budget first: the camera is framed on the most complete surface (or the
    // original) so that every picture shares it.
    let mut decoded = Vec::new();
    for &b in &specs {
        let (m, dec) = decode_mesh(
            &d,
            &input,
            b,
            level,
            None,
            Default::default(),
            Default::default(),
        )?;
        decoded.push((m, dec));
    }
    let frame: &Mesh = match &orig {
        Some(m) => m,
        None => decoded
            .iter()
            .map(|(m, _)| m)
            .rev()
            .find(|m| !m.triangles.is_empty())
            .ok_or_else(|| {
                Error::invalid(format!(
                    "{}: every budget decodes to an empty surface",
                    input.display()
                ))
            })?,
    };
    let cam = Camera::fit(&frame.positions, &v, tw, th)?;

    let scale = if tw >= 360 { 2 } else { 1 };
    let line = font::text_height(scale) as i64 + 6;
    let label_h = 2 * line + 12;
    let gap = 8i64;
    let sheet_w = cols as i64 * tw as i64 + (cols as i64 + 1) * gap;
    let sheet_h = rows as i64 * (th as i64 + label_h) + (rows as i64 + 1) * gap;
    let mut sheet = Canvas::new(sheet_w as usize, sheet_h as usize, [255; 3])?;
    println!("bytes used  passes  triangles  PSNR (dB)");
    for (k, (m, dec)) in decoded.iter().enumerate() {
        let (col, row) = ((k % cols) as i64, (k / cols) as i64);
        let x = gap + col * (tw as i64 + gap);
        let y = gap + row * (th as i64 + label_h + gap);
        let r = stage("rendering", || render::render(m, &cam, &opts))?;
        sheet.blit(&r.image, x, y);
        let psnr = match &orig {
            Some(o) if !m.triangles.is_empty() => {
                let metric = CompareOptions {
                    samples,
                    ..CompareOptions::default()
                };
                Some(stage("measuring", || compare(o, m, &metric))?.psnr)
            }
            _ => None,
        };
        println!(
            "{:>10}  {:>6}  {:>9}  {}",
            dec.bytes_used,
            dec.passes_complete,
            m.triangles.len(),
            psnr.map(|p| format!("{p:.2}"))
                .unwrap_or_else(|| "-".into())
        );
        let ink = [25, 25, 25];
        let grey = [100, 100, 100];
        let mut top = size_label(dec.bytes_used);
        if dec.complete {
            top += " (all)";
        }
        let tx = x + 4;
        sheet.text(tx, y + th as i64 + 8, &top, scale, ink);
        let bottom = match psnr {
            Some(p) if p.is_finite() => format!("PSNR {p:.1} dB"),
            Some(_) => "PSNR exact".to_string(),
            None if m.triangles.is_empty() => "empty surface".to_string(),
            None => format!("{} triangles", m.triangles.len()),
        };
        sheet.text(tx, y + th as i64 + 8 + line, &bottom, scale, grey);
    }
    sheet.write_png(&output)?;
    println!(
        "wrote         {} ({} pictures of {tw} x {th})",
        output.display(),
        decoded.len()
    );
    Ok(())
}
