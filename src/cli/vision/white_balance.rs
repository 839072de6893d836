//! `serra vision white-balance`: the gains that undo the colour of the
//! cell's light, from a grey reference in one image.

use std::path::PathBuf;
use std::process::ExitCode;

use serde_json::json;
use serra_vision::detect::{self, white_balance::WhiteBalance};

use crate::cli::input_error;

/// Arguments of `serra vision white-balance`.
#[derive(clap::Args)]
pub struct WhiteBalanceArgs {
    /// An image of the grey reference under the cell's light.
    pub image: PathBuf,
    /// The reference's rectangle in the image: left, top, width, height
    /// (px).
    #[arg(long, value_name = "X,Y,W,H")]
    pub region: String,
    /// Print JSON (`gains_rgb`, `cast_rgb`, `region`).
    #[arg(long)]
    pub json: bool,
}

/// `X,Y,W,H` as four whole numbers.
fn parse_region(s: &str) -> anyhow::Result<(i32, i32, i32, i32)> {
    let whole = |v: f64| (v.fract() == 0.0 && v.abs() <= f64::from(i32::MAX)).then_some(v as i32);
    match crate::cli::numbers::<4>(s, ',').map(|v| v.map(whole)) {
        Ok([Some(x), Some(y), Some(w), Some(h)]) => Ok((x, y, w, h)),
        _ => Err(input_error(format!(
            "--region {s:?}: expected four whole numbers X,Y,W,H (px)"
        ))),
    }
}

/// Run `serra vision white-balance`.
pub fn run(a: WhiteBalanceArgs) -> anyhow::Result<ExitCode> {
    let region = parse_region(&a.region)?;
    let img = detect::read_image(&a.image)
        .map_err(|e| input_error(format!("{}: {e}", a.image.display())))?;
    let wb = WhiteBalance::from_region(&img, region)
        .map_err(|e| input_error(format!("{}: {e}", a.image.display())))?;
    let g = wb.gains_rgb;
    // The light's colour relative to white, the gains' reciprocal (mean 1).
    let inv = g.map(|x| 1.0 / x);
    let m = (inv[0] + inv[1] + inv[2]) / 3.0;
    let cast = inv.map(|x| x / m);
    let flag = format!("{:.4}:{:.4}:{:.4}", g[0], g[1], g[2]);
    if a.json {
        println!(
            "{}",
            json!({
                "image": a.image.display().to_string(),
                "region": [region.0, region.1, region.2, region.3],
                "gains_rgb": g,
                "cast_rgb": cast,
                "white_balance": flag,
            })
        );
    } else {
        println!(
            "light colour (R:G:B)  {:.3}:{:.3}:{:.3}",
            cast[0], cast[1], cast[2]
        );
        println!("gains (R:G:B)         {flag}");
        println!("use                   serra detect --white-balance {flag} ...");
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_region_is_four_whole_numbers() {
        assert_eq!(parse_region("10, 20,30,40").unwrap(), (10, 20, 30, 40));
        for bad in ["10,20,30", "a,b,c,d", "1,2,3,4,5", "1.5,2,3,4"] {
            let e = parse_region(bad).unwrap_err().to_string();
            assert!(e.contains("--region"), "{bad}: {e}");
        }
    }
}
