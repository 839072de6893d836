use opencv::{
    core::{Point, Rect, Scalar, Vector},
    imgcodecs, imgproc,
    prelude::*,
};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mut m = imgcodecs::imread(&a[1], imgcodecs::IMREAD_COLOR).unwrap();
    let gt = serra_vision::ground_truth::GroundTruth::from_file(
        &std::path::Path::new(&a[1]).with_extension("json"),
    )
    .unwrap();
    for p in &gt.plants {
        let c = Point::new(p.pot_centre_px[0] as i32, p.pot_centre_px[1] as i32);
        imgproc::circle(
            &mut m,
            c,
            p.pot_radius_px as i32,
            Scalar::new(0., 255., 255., 0.),
            1,
            imgproc::LINE_AA,
            0,
        )
        .unwrap();
        imgproc::circle(
            &mut m,
            c,
            3,
            Scalar::new(0., 0., 255., 0.),
            -1,
            imgproc::LINE_AA,
            0,
        )
        .unwrap();
        if !p.empty {
            imgproc::circle(
                &mut m,
                c,
                p.canopy_radius_px as i32,
                Scalar::new(255., 0., 255., 0.),
                1,
                imgproc::LINE_AA,
                0,
            )
            .unwrap();
        }
    }
    if a.len() > 3 {
        let v: Vec<i32> = a[3].split(',').map(|s| s.parse().unwrap()).collect();
        let r = Mat::roi(&m, Rect::new(v[0], v[1], v[2], v[3]))
            .unwrap()
            .try_clone()
            .unwrap();
        let mut big = Mat::default();
        imgproc::resize(
            &r,
            &mut big,
            opencv::core::Size::new(v[2] * 2, v[3] * 2),
            0.,
            0.,
            imgproc::INTER_NEAREST,
        )
        .unwrap();
        m = big;
    }
    imgcodecs::imwrite(&a[2], &m, &Vector::new()).unwrap();
}
