//! `serra vision bench`: the detector against a FarmBot-style baseline
//! (median blur 15, HSV in-range, closing, contours) on the same images,
//! one OpenCV thread each, frames decoded beforehand.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use serra_vision::detect::{self, baseline, Detector};

use super::{expand_images, progress};
use crate::cli::detect::params_from;
use crate::cli::input_error;

/// Arguments of `serra vision bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// Images or folders.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Repetitions over the set.
    #[arg(long, default_value_t = 3)]
    pub reps: usize,
    /// Image scale at the rims (mm/px) for the expected pot size.
    #[arg(long)]
    pub mm_per_px: Option<f64>,
    /// Pot rim diameter (mm).
    #[arg(long)]
    pub pot_diameter_mm: Option<f64>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Run `serra vision bench`.
pub fn run(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let _ = opencv_threads_one();
    let paths = expand_images(&a.images)?;
    let mut frames = Vec::new();
    for p in &paths {
        frames.push(detect::read_image(p).map_err(|e| input_error(e.to_string()))?);
    }
    let params = params_from(a.mm_per_px, a.pot_diameter_mm)?;
    let mut det = Detector::new(params).map_err(|e| input_error(e.to_string()))?;
    let reps = a.reps.max(1);
    let bar = progress((2 * reps * frames.len()) as u64, "bench");
    let (mut ours, mut base) = (Vec::new(), Vec::new());
    let mut plants = (0usize, 0usize);
    for _ in 0..reps {
        for f in &frames {
            let t = Instant::now();
            let d = det.detect(f)?;
            ours.push(t.elapsed().as_secs_f64() * 1e3);
            plants.0 += d.plants.len();
            bar.inc(1);
            let t = Instant::now();
            let b = baseline::detect(f)?;
            base.push(t.elapsed().as_secs_f64() * 1e3);
            plants.1 += b.len();
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let (sum_o, sum_b): (f64, f64) = (ours.iter().sum(), base.iter().sum());
    let (mo, mb) = (median(ours), median(base));
    println!("frames             {} x {} reps", frames.len(), reps);
    println!("serra detect       median {mo:.2} ms/frame, total {sum_o:.0} ms");
    println!("farmbot baseline   median {mb:.2} ms/frame, total {sum_b:.0} ms");
    println!(
        "speed-up           {:.1}x per frame (median), {:.1}x over the set",
        mb / mo,
        sum_b / sum_o
    );
    println!(
        "plants per frame   serra {:.1}, baseline {:.1}",
        plants.0 as f64 / (reps * frames.len()) as f64,
        plants.1 as f64 / (reps * frames.len()) as f64
    );
    Ok(ExitCode::SUCCESS)
}

fn opencv_threads_one() -> Result<(), serra_vision::detect::DetectError> {
    detect::set_opencv_threads(1)
}
