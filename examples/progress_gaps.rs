//! How steadily the progress callback is called, and how soon a cancel takes effect: encodes a
//! mesh, decodes the file and extracts its surface with a callback that records when it is
//! called, then prints the longest gap between reports (and the stage and fraction before it)
//! per call; then cancels encodes and decodes from another thread at several moments and
//! prints the time from the cancel request to the call's return.
//!
//! `cargo run --release --example progress_gaps -- MESH [--resolution N] [--sign RULE]
//! [--cancels K]`; prints one line per measurement.

use libsdv::Error;
use libsdv::Signing;
use libsdv::Sizing;
use libsdv::{encode_mesh_with, Budget, Decoder, EncodeOptions};
use libsdv::{Progress, Reporter, Stage};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// One report: when, which stage, which fraction.
type Seen = (Duration, Stage, f64);

/// Runs `f` with a recording reporter; returns the reports and the call's duration.
fn record<T>(f: impl FnOnce(Progress<'_>) -> T) -> (T, Vec<Seen>, Duration) {
    let t0 = Instant::now();
    let seen = Mutex::new(Vec::new());
    let r = Reporter::new(|s, x| {
        seen.lock().unwrap().push((t0.elapsed(), s, x));
        true
    });
    let out = f(r.progress());
    let took = t0.elapsed();
    (out, seen.into_inner().unwrap(), took)
}

/// The longest gap between reports (the start and the return count as reports), and the
/// report before it.
fn longest_gap(seen: &[Seen], took: Duration) -> (Duration, String) {
    let mut last = (Duration::ZERO, "start".to_string());
    let mut worst = (Duration::ZERO, String::new());
    let ends = seen
        .iter()
        .map(|&(t, s, x)| (t, format!("{s:?} {x:.3}")))
        .chain([(took, "return".to_string())]);
    for (t, what) in ends {
        if t - last.0 > worst.0 {
            worst = (t - last.0, format!("after {} before {what}", last.1));
        }
        last = (t, what);
    }
    worst
}

/// Runs `f` with a callback that says stop once another thread asks, `at` after the start;
/// returns the time from that request to the return, and whether the call was cancelled.
fn cancel_at<T>(
    at: Duration,
    f: impl FnOnce(Progress<'_>) -> libsdv::Result<T> + Send,
) -> (Duration, bool) {
    let stop = AtomicBool::new(false);
    let asked = Mutex::new(None::<Instant>);
    let r = Reporter::new(|_, _| !stop.load(Ordering::Acquire));
    let (out, done) = std::thread::scope(|s| {
        let t = s.spawn(|| {
            std::thread::sleep(at);
            *asked.lock().unwrap() = Some(Instant::now());
            stop.store(true, Ordering::Release);
        });
        let out = f(r.progress());
        let done = Instant::now();
        t.join().unwrap();
        (out, done)
    });
    let asked = asked.into_inner().unwrap().unwrap();
    let cancelled = matches!(out, Err(Error::Cancelled));
    (done.saturating_duration_since(asked), cancelled)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut path = None;
    let mut res = 192usize;
    let mut sign = Signing::Auto;
    let mut cancels = 8usize;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--resolution" => res = it.next().ok_or("--resolution N")?.parse()?,
            "--cancels" => cancels = it.next().ok_or("--cancels K")?.parse()?,
            "--sign" => {
                sign = match it.next().ok_or("--sign RULE")?.as_str() {
                    "auto" => Signing::Auto,
                    "pseudonormal" => Signing::Pseudonormal,
                    "paper" => Signing::Paper,
                    "winding" => Signing::Winding,
                    "unsigned" => Signing::Unsigned,
                    s => return Err(format!("unknown sign rule {s}").into()),
                }
            }
            p => path = Some(p.to_string()),
        }
    }
    let path = path.ok_or("usage: progress_gaps MESH [--resolution N] [--sign RULE]")?;
    let mesh = libsdv::mesh::read(std::path::Path::new(&path))?;
    let opts = EncodeOptions {
        sizing: Sizing::Resolution(res),
        sign,
        ..EncodeOptions::default()
    };
    let name = std::path::Path::new(&path)
        .file_name()
        .map_or(path.clone(), |n| n.to_string_lossy().into_owned());

    let (out, seen, took) = record(|p| encode_mesh_with(&mesh, &opts, p));
    let (bytes, report) = out?;
    let (gap, where_) = longest_gap(&seen, took);
    let in_distance = seen.iter().filter(|s| s.1 == Stage::Distance).count();
    println!(
        "{name} r{res} encode: {:.3} s, {} reports ({in_distance} in Distance), longest gap \
         {:.1} ms ({where_}); sign {}",
        took.as_secs_f64(),
        seen.len(),
        gap.as_secs_f64() * 1e3,
        report.distance.as_ref().map_or("-", |d| d.signing.name())
    );

    if let Some(d) = &report.distance {
        println!(
            "{name} r{res} distance phases: repair {:.3} s, zero set {:.3} s, sweeps {:.3} s, \
             signing {:.3} s (winding {:.3} s, {} evaluations); transform {:.3} s, coding {:.3} s",
            d.time_repair.as_secs_f64(),
            d.time_zero_set.as_secs_f64(),
            d.time_sweep.as_secs_f64(),
            (d.time_propagation - d.time_sweep).as_secs_f64(),
            d.time_winding.as_secs_f64(),
            d.winding_evaluations,
            report.time_transform.as_secs_f64(),
            report.time_coding.as_secs_f64()
        );
    }
    let dec = Decoder::open(&bytes)?;
    let (out, seen, took) = record(|p| dec.decode_with_progress(Budget::All, 0, p));
    let decoded = out?;
    let (gap, where_) = longest_gap(&seen, took);
    println!(
        "{name} r{res} decode: {:.3} s, {} reports, longest gap {:.1} ms ({where_})",
        took.as_secs_f64(),
        seen.len(),
        gap.as_secs_f64() * 1e3
    );
    let (out, seen, took) =
        record(|p| libsdv::surface::try_extract_mesh_at_with(&decoded.volume, 0.0, p));
    let m = out?;
    let (gap, where_) = longest_gap(&seen, took);
    println!(
        "{name} r{res} surface: {:.3} s, {} triangles, {} reports, longest gap {:.1} ms \
         ({where_})",
        took.as_secs_f64(),
        m.triangles.len(),
        seen.len(),
        gap.as_secs_f64() * 1e3
    );

    let encode_s = {
        let t = Instant::now();
        encode_mesh_with(&mesh, &opts, Progress::NONE)?;
        t.elapsed()
    };
    println!(
        "{name} r{res} encode without progress: {:.3} s",
        encode_s.as_secs_f64()
    );
    let mut worst = Duration::ZERO;
    let mut all_cancelled = true;
    for c in 0..cancels {
        let at = encode_s.mul_f64((c as f64 + 0.5) / cancels as f64);
        let (lat, cancelled) = cancel_at(at, |p| encode_mesh_with(&mesh, &opts, p));
        all_cancelled &= cancelled;
        worst = worst.max(lat);
        println!(
            "{name} r{res} cancel encode at {:.2} s: returned {:.1} ms later{}",
            at.as_secs_f64(),
            lat.as_secs_f64() * 1e3,
            if cancelled { "" } else { " (not cancelled)" }
        );
    }
    println!(
        "{name} r{res} cancel encode: worst {:.1} ms{}",
        worst.as_secs_f64() * 1e3,
        if all_cancelled { "" } else { ", some finished" }
    );
    let decode_s = {
        let t = Instant::now();
        dec.decode(Budget::All, 0)?;
        t.elapsed()
    };
    let mut worst = Duration::ZERO;
    for c in 0..cancels {
        let at = decode_s.mul_f64((c as f64 + 0.5) / cancels as f64);
        let (lat, _) = cancel_at(at, |p| dec.decode_with_progress(Budget::All, 0, p));
        worst = worst.max(lat);
    }
    println!(
        "{name} r{res} cancel decode ({:.2} s): worst {:.1} ms",
        decode_s.as_secs_f64(),
        worst.as_secs_f64() * 1e3
    );
    Ok(())
}
