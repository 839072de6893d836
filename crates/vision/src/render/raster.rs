//! Scanline polygon filling with a per-pixel callback (even-odd rule over
//! any number of rings, so a ring with a hole is an annulus).

/// Call `f(x, y)` for every pixel whose centre lies inside the polygon
/// made of `rings` (even-odd), clipped to a `width` x `height` image.
pub fn fill_rings(
    rings: &[&[[f64; 2]]],
    width: usize,
    height: usize,
    mut f: impl FnMut(usize, usize),
) {
    let mut ymin = f64::INFINITY;
    let mut ymax = f64::NEG_INFINITY;
    for r in rings {
        for p in r.iter() {
            if !p[0].is_finite() || !p[1].is_finite() {
                return;
            }
            ymin = ymin.min(p[1]);
            ymax = ymax.max(p[1]);
        }
    }
    if ymax < 0.0 || ymin > height as f64 {
        return;
    }
    let y0 = ((ymin - 0.5).ceil().max(0.0)) as usize;
    let y1 = ((ymax - 0.5).floor().min(height as f64 - 1.0)) as i64;
    if y1 < y0 as i64 {
        return;
    }
    let mut xs: Vec<f64> = Vec::with_capacity(16);
    for y in y0..=(y1 as usize) {
        let yc = y as f64 + 0.5;
        xs.clear();
        for r in rings {
            let n = r.len();
            if n < 3 {
                continue;
            }
            for i in 0..n {
                let a = r[i];
                let b = r[(i + 1) % n];
                if (a[1] <= yc) != (b[1] <= yc) {
                    let t = (yc - a[1]) / (b[1] - a[1]);
                    xs.push(a[0] + t * (b[0] - a[0]));
                }
            }
        }
        xs.sort_by(|a, b| a.total_cmp(b));
        for pair in xs.chunks_exact(2) {
            let xa = (pair[0] - 0.5).ceil().max(0.0);
            let xb = (pair[1] - 0.5).ceil().min(width as f64);
            if xb <= xa {
                continue;
            }
            for x in (xa as usize)..(xb as usize) {
                f(x, y);
            }
        }
    }
}

/// Point-in-polygon (even-odd) for a 2D ring.
pub fn inside(ring: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut c = false;
    let n = ring.len();
    for i in 0..n {
        let a = ring[i];
        let b = ring[(i + 1) % n];
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                c = !c;
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_and_annulus_cover_the_right_pixels() {
        let sq = [[10.0, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]];
        let mut n = 0;
        fill_rings(&[&sq], 100, 100, |x, y| {
            assert!((10..20).contains(&x) && (10..20).contains(&y));
            n += 1;
        });
        assert_eq!(n, 100);
        let hole = [[12.0, 12.0], [18.0, 12.0], [18.0, 18.0], [12.0, 18.0]];
        let mut m = 0;
        fill_rings(&[&sq, &hole], 100, 100, |_, _| m += 1);
        assert_eq!(m, 100 - 36);
        // Clipped at the border, and never outside the image.
        let big = [
            [-50.0, -50.0],
            [150.0, -50.0],
            [150.0, 150.0],
            [-50.0, 150.0],
        ];
        let mut k = 0;
        fill_rings(&[&big], 100, 80, |x, y| {
            assert!(x < 100 && y < 80);
            k += 1;
        });
        assert_eq!(k, 8000);
        assert!(inside(&sq, [15.0, 15.0]) && !inside(&sq, [25.0, 15.0]));
    }
}
