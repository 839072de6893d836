//! Synthetic top-down frames for tests and benchmarks: a bench, dark pots
//! with soil, rosettes of elliptical green leaves, pink flowers.

use opencv::core::{Mat, Point, Scalar, Size, CV_8UC3};
use opencv::imgproc;

use super::DetectError;

/// A plant to draw (px).
#[derive(Debug, Clone)]
pub struct Drawn {
    /// Stem point (u, v).
    pub c: (i32, i32),
    /// Pot rim radius.
    pub pot_r: i32,
    /// Canopy radius.
    pub canopy_r: i32,
    /// Leaves.
    pub leaves: i32,
    /// Flowers.
    pub flowers: i32,
    /// Angle of the first leaf (rad).
    pub phase: f64,
}

/// Draw a frame: grey-brown bench, empty pots `(u, v, r)`, then the plants.
pub fn frame(
    w: i32,
    h: i32,
    plants: &[Drawn],
    empty: &[(i32, i32, i32)],
) -> Result<Mat, DetectError> {
    let mut m = Mat::new_size_with_default(
        Size::new(w, h),
        CV_8UC3,
        Scalar::new(95.0, 110.0, 120.0, 0.0),
    )?;
    for &(x, y, r) in empty {
        pot(&mut m, (x, y), r)?;
    }
    for p in plants {
        pot(&mut m, p.c, p.pot_r)?;
        for k in 0..p.leaves {
            let a = p.phase + f64::from(k) * std::f64::consts::TAU / f64::from(p.leaves);
            let len = f64::from(p.canopy_r) * 0.5;
            let cx = f64::from(p.c.0) + a.cos() * len;
            let cy = f64::from(p.c.1) + a.sin() * len;
            imgproc::ellipse(
                &mut m,
                Point::new(cx as i32, cy as i32),
                Size::new(len as i32, (len * 0.42) as i32),
                a.to_degrees(),
                0.0,
                360.0,
                Scalar::new(40.0, 120.0 + f64::from(k % 3) * 15.0, 50.0, 0.0),
                -1,
                imgproc::LINE_8,
                0,
            )?;
        }
        for k in 0..p.flowers {
            let a = p.phase + 0.3 + f64::from(k) * std::f64::consts::TAU / f64::from(p.flowers);
            let d = f64::from(p.canopy_r) * 0.35;
            let fx = f64::from(p.c.0) + a.cos() * d;
            let fy = f64::from(p.c.1) + a.sin() * d;
            imgproc::circle(
                &mut m,
                Point::new(fx as i32, fy as i32),
                (f64::from(p.pot_r) * 0.18).max(3.0) as i32,
                Scalar::new(160.0, 60.0, 230.0, 0.0),
                -1,
                imgproc::LINE_8,
                0,
            )?;
        }
    }
    Ok(m)
}

fn pot(m: &mut Mat, c: (i32, i32), r: i32) -> Result<(), DetectError> {
    let p = Point::new(c.0, c.1);
    imgproc::circle(
        m,
        p,
        r,
        Scalar::new(30.0, 30.0, 35.0, 0.0),
        -1,
        imgproc::LINE_8,
        0,
    )?;
    imgproc::circle(
        m,
        p,
        r * 85 / 100,
        Scalar::new(30.0, 50.0, 75.0, 0.0),
        -1,
        imgproc::LINE_8,
        0,
    )?;
    Ok(())
}

/// A 3 x 4 pallet of touching plants filling a `w` x `h` frame.
pub fn pallet(w: i32, h: i32) -> Result<Mat, DetectError> {
    let (pw, ph) = (w / 4, h / 3);
    let pot_r = (pw.min(ph) as f64 * 0.3) as i32;
    let mut v = Vec::new();
    for r in 0..3 {
        for c in 0..4 {
            v.push(Drawn {
                c: (pw / 2 + c * pw, ph / 2 + r * ph),
                pot_r,
                canopy_r: (f64::from(pot_r) * 1.8) as i32,
                leaves: 9 + (r * 4 + c) % 5,
                flowers: (r * 4 + c) % 4,
                phase: f64::from(r * 7 + c),
            });
        }
    }
    frame(w, h, &v, &[])
}
