//! Varied pallets and survey poses for the fixture set, and the frames of
//! one fixture index (image i depends only on the set's seed and i).
//!
//! Layouts: `grid` (3 x 5 on 180 mm, like the built-in scenario), `dense`
//! (large canopies that touch and overlap their neighbours), `sparse`
//! (young plants, gaps, empty pots), `staggered` (small pots in offset
//! rows) and `mixed` (any size, jittered positions, many empty pots).
//!
//! Two looks ([`Style`]): the standard one the detector was developed on,
//! and a held-out one (other pots, leaves and light) for judging it on
//! what it was not tuned on.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serra_motion::scenario::{
    Conveyor, FlowerColour, LeafLook, Pallet, Plant, Pot, PotColour, Scenario,
};
use serra_motion::RobotModel;

use super::noise::sub_seed;
use super::{post, render, sample_conditions, Conditions, RenderError, RenderRequest};
use crate::camera_model::CameraModel;
use crate::ground_truth::GroundTruth;
use crate::pallet::{PotGrid, OFFSET_ROWS_140_160, SQUARE_176, SQUARE_180};

/// The layouts the generator draws from.
pub const LAYOUTS: [&str; 5] = ["grid", "dense", "sparse", "staggered", "mixed"];

fn mm(v: f64) -> f64 {
    (v * 10.0).round() / 10.0
}

struct Ranges {
    rim: (f64, f64),
    height: (f64, f64),
    canopy: (f64, f64),
    canopy_h: (f64, f64),
    leaves: (u32, u32),
    flowers: (u32, u32),
    empty: f64,
    missing: f64,
    jitter: f64,
}

/// The look of a generated set.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Style {
    /// Black, terracotta and green pots; heart-shaped, silver-marbled
    /// leaves; the lamps of [`sample_conditions`]. The committed fixtures.
    #[default]
    Standard,
    /// Held out: white, grey, blue and black pots; plain, rounder,
    /// yellow-green leaves ([`LeafLook::Plain`]) on two plants in three;
    /// other lamps (orange sodium, purple LED, blue-white) and a wider
    /// range of brightness. The detector was not tuned on any of it.
    Holdout,
}

impl Style {
    /// The style named `standard` or `holdout`.
    pub fn from_name(name: &str) -> Option<Style> {
        match name {
            "standard" => Some(Style::Standard),
            "holdout" => Some(Style::Holdout),
            _ => None,
        }
    }

    fn pot_colour(self, rng: &mut ChaCha8Rng) -> PotColour {
        match (self, rng.gen_range(0..3)) {
            (Style::Standard, 0) => PotColour::Black,
            (Style::Standard, 1) => PotColour::Terracotta,
            (Style::Standard, _) => PotColour::Green,
            (Style::Holdout, k) => match (k, rng.gen_bool(0.5)) {
                (0, _) => PotColour::White,
                (1, _) => PotColour::Grey,
                (_, true) => PotColour::Blue,
                (_, false) => PotColour::Black,
            },
        }
    }

    fn leaf_look(self, rng: &mut ChaCha8Rng) -> LeafLook {
        match self {
            Style::Standard => LeafLook::Marbled,
            Style::Holdout if rng.gen_bool(2.0 / 3.0) => LeafLook::Plain,
            Style::Holdout => LeafLook::Marbled,
        }
    }

    /// The light of one frame.
    pub fn conditions(self, rng: &mut ChaCha8Rng) -> Conditions {
        let mut c = sample_conditions(rng);
        if self == Style::Holdout {
            let cast = match rng.gen_range(0..4) {
                0 => [1.16, 1.0, 0.78], // orange (high-pressure sodium)
                1 => [1.1, 0.9, 1.16],  // purple (red and blue grow LEDs)
                2 => [0.9, 0.98, 1.15], // blue-white (cold LEDs)
                _ => [1.0, 1.0, 1.0],
            };
            c.colour_cast = cast;
            c.light = rng.gen_range(0.5..1.45);
        }
        c
    }
}

/// A one-pallet scenario with the given layout (`LAYOUTS`), id `id`.
pub fn generate_pallet(rng: &mut ChaCha8Rng, id: &str, layout: &str) -> Scenario {
    generate_styled_pallet(rng, id, layout, Style::Standard)
}

/// As [`generate_pallet`], in a [`Style`].
pub fn generate_styled_pallet(
    rng: &mut ChaCha8Rng,
    id: &str,
    layout: &str,
    style: Style,
) -> Scenario {
    let r = match layout {
        "dense" => Ranges {
            rim: (63.0, 76.0),
            height: (102.0, 120.0),
            canopy: (112.0, 142.0),
            canopy_h: (90.0, 140.0),
            leaves: (16, 28),
            flowers: (2, 11),
            empty: 0.03,
            missing: 0.0,
            jitter: 6.0,
        },
        "sparse" => Ranges {
            rim: (58.0, 72.0),
            height: (100.0, 118.0),
            canopy: (55.0, 95.0),
            canopy_h: (50.0, 90.0),
            leaves: (6, 13),
            flowers: (0, 3),
            empty: 0.15,
            missing: 0.35,
            jitter: 10.0,
        },
        "staggered" => Ranges {
            rim: (45.0, 57.0),
            height: (85.0, 100.0),
            canopy: (60.0, 92.0),
            canopy_h: (55.0, 95.0),
            leaves: (8, 16),
            flowers: (0, 6),
            empty: 0.08,
            missing: 0.05,
            jitter: 5.0,
        },
        "mixed" => Ranges {
            rim: (48.0, 80.0),
            height: (88.0, 130.0),
            canopy: (60.0, 140.0),
            canopy_h: (60.0, 140.0),
            leaves: (6, 26),
            flowers: (0, 9),
            empty: 0.2,
            missing: 0.1,
            jitter: 18.0,
        },
        _ => Ranges {
            rim: (60.0, 75.0),
            height: (100.0, 120.0),
            canopy: (85.0, 125.0),
            canopy_h: (80.0, 140.0),
            leaves: (9, 22),
            flowers: (0, 8),
            empty: 0.07,
            missing: 0.0,
            jitter: 8.0,
        },
    };
    let grid: Vec<(f64, f64)> = if layout == "staggered" {
        // Rows a.y apart, places b.z apart along a row, odd rows shifted
        // by a.z (half a place).
        let PotGrid { a_mm, b_mm, .. } = OFFSET_ROWS_140_160;
        let mut g = Vec::new();
        for row in 0..4 {
            for col in 0..6 {
                let off = if row % 2 == 1 { a_mm[1] } else { 0.0 };
                g.push((
                    (row as f64 - 1.5) * a_mm[0],
                    (col as f64 - 2.75) * b_mm[1] + off,
                ));
            }
        }
        g
    } else {
        let square = if layout == "dense" {
            SQUARE_176
        } else {
            SQUARE_180
        };
        let pitch = square.a_mm[0];
        let mut g = Vec::new();
        for row in 0..3 {
            for col in 0..5 {
                g.push(((row as f64 - 1.0) * pitch, (col as f64 - 2.0) * pitch));
            }
        }
        g
    };
    let mut pots = Vec::new();
    for (k, (dy, dz)) in grid.into_iter().enumerate() {
        if rng.gen_bool(r.missing) {
            continue;
        }
        let colour = style.pot_colour(rng);
        let empty = rng.gen_bool(r.empty);
        let plant = (!empty).then(|| Plant {
            canopy_radius_mm: mm(rng.gen_range(r.canopy.0..r.canopy.1)),
            canopy_height_mm: mm(rng.gen_range(r.canopy_h.0..r.canopy_h.1)),
            leaves: rng.gen_range(r.leaves.0..=r.leaves.1),
            flowers: rng.gen_range(r.flowers.0..=r.flowers.1),
            flower_colour: match rng.gen_range(0..4) {
                0 => FlowerColour::Pink,
                1 => FlowerColour::Magenta,
                2 => FlowerColour::Red,
                _ => FlowerColour::White,
            },
            seed: rng.gen(),
            leaf_look: style.leaf_look(rng),
        });
        pots.push(Pot {
            id: format!("{id}-{:02}", k + 1),
            dy: mm(dy + rng.gen_range(-r.jitter..r.jitter)),
            dz: mm(dz + rng.gen_range(-r.jitter..r.jitter)),
            rim_radius_mm: mm(rng.gen_range(r.rim.0..r.rim.1)),
            height_mm: mm(rng.gen_range(r.height.0..r.height.1)),
            colour,
            plant,
        });
    }
    Scenario {
        bench_x: -620.0,
        conveyor: Conveyor {
            speed_mm_s: 150.0,
            work_y: 0.0,
            pitch_mm: 800.0,
            in_place_window_mm: 5.0,
        },
        pallets: vec![Pallet {
            id: id.to_string(),
            length_y_mm: 600.0,
            width_z_mm: 1000.0,
            centre_z: 1000.0,
            pots,
        }],
    }
}

/// What a fixture set is made of.
#[derive(Debug, Clone)]
pub struct SetSpec {
    /// The set's seed.
    pub seed: u64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// The nominal camera (scaled to the image size).
    pub camera: CameraModel,
    /// The robot.
    pub robot: RobotModel,
    /// A scenario to take pallets from (cycled), instead of generated ones.
    pub scenario: Option<Scenario>,
    /// Write lossless PNG instead of JPEG.
    pub png: bool,
    /// The look of generated pallets and of the light.
    pub style: Style,
}

/// One file of a fixture set: a JPEG and its ground truth.
#[derive(Debug, Clone)]
pub struct FixtureFrame {
    /// File stem (`img_0003`, `img_0003_laser_off`).
    pub stem: String,
    /// File name (`stem.jpg` or `stem.png`).
    pub file: String,
    /// The encoded image.
    pub bytes: Vec<u8>,
    /// The ground truth (its `image` is `file`).
    pub truth: GroundTruth,
}

/// Whether index `i` gets a laser on/off pair.
pub fn has_pair(i: u64) -> bool {
    i % 4 == 3
}

/// The frames of fixture index `i`: one image, or a laser-on image and
/// its laser-off twin (every fourth index).
pub fn fixture_frames(spec: &SetSpec, i: u64) -> Result<Vec<FixtureFrame>, RenderError> {
    let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(spec.seed, i));
    let camera = spec.camera.scaled_to(spec.width, spec.height);
    let (scenario, pallet, layout) = match &spec.scenario {
        Some(s) if !s.pallets.is_empty() => {
            let p = (i as usize) % s.pallets.len();
            (s.clone(), p, "scenario".to_string())
        }
        _ => {
            let layout = LAYOUTS[rng.gen_range(0..LAYOUTS.len())];
            let id = format!("F{i:03}");
            (
                generate_styled_pallet(&mut rng, &id, layout, spec.style),
                0,
                layout.to_string(),
            )
        }
    };
    let pal = &scenario.pallets[pallet];
    let (cy, cz) = (scenario.conveyor.work_y, pal.centre_z);
    let mut commands = None;
    for _ in 0..32 {
        let y = cy + rng.gen_range(-0.23..0.23) * pal.length_y_mm;
        let z = cz + rng.gen_range(-0.3..0.3) * pal.width_z_mm;
        if let Ok(u) = camera.survey_commands(&spec.robot, y, z) {
            commands = Some(u);
            break;
        }
    }
    let commands = match commands {
        Some(u) => u,
        None => camera.survey_commands(&spec.robot, cy, cz)?,
    };
    let mut conditions = spec.style.conditions(&mut rng);
    if spec.png {
        conditions.jpeg_quality = None;
    }
    let ext = if spec.png { "png" } else { "jpg" };
    let pair = has_pair(i);
    let laser_on = pair || rng.gen_bool(0.6);
    let noise_seed: u64 = rng.gen();
    let quality = conditions.jpeg_quality.unwrap_or(85);
    let mut out = Vec::new();
    let variants: Vec<(bool, String)> = if pair {
        vec![
            (true, format!("img_{i:04}")),
            (false, format!("img_{i:04}_laser_off")),
        ]
    } else {
        vec![(laser_on, format!("img_{i:04}"))]
    };
    let names: Vec<String> = variants.iter().map(|(_, s)| format!("{s}.{ext}")).collect();
    for (k, (on, stem)) in variants.iter().enumerate() {
        let req = RenderRequest {
            scenario: &scenario,
            pallets: vec![(pallet, scenario.conveyor.work_y)],
            robot: &spec.robot,
            camera: &camera,
            commands,
            laser_on: *on,
            conditions: &conditions,
            noise_seed: noise_seed ^ (k as u64 * 0x9E37),
        };
        let r = render(&req)?;
        let bytes = if spec.png {
            post::encode_png(&r.image)
        } else {
            post::encode_jpeg(&r.image, quality)
        }
        .map_err(|e| RenderError::Conditions(format!("image encoding: {e}")))?;
        let mut truth = r.truth;
        truth.image = names[k].clone();
        truth.seed = spec.seed;
        truth.index = i;
        truth.layout = layout.clone();
        truth.pair = pair.then(|| names[1 - k].clone());
        out.push(FixtureFrame {
            stem: stem.clone(),
            file: names[k].clone(),
            bytes,
            truth,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn colours_and_looks(style: Style) -> (Vec<PotColour>, Vec<LeafLook>) {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut colours = Vec::new();
        let mut looks = Vec::new();
        for layout in LAYOUTS {
            let s = generate_styled_pallet(&mut rng, "T", layout, style);
            for pot in &s.pallets[0].pots {
                colours.push(pot.colour);
                looks.extend(pot.plant.as_ref().map(|p| p.leaf_look));
            }
        }
        (colours, looks)
    }

    #[test]
    fn styles_draw_their_own_pots_and_leaves() {
        let (c, l) = colours_and_looks(Style::Standard);
        assert!(c.iter().all(|c| matches!(
            c,
            PotColour::Black | PotColour::Terracotta | PotColour::Green
        )));
        assert!(l.iter().all(|l| *l == LeafLook::Marbled));
        let (c, l) = colours_and_looks(Style::Holdout);
        assert!(c
            .iter()
            .all(|c| !matches!(c, PotColour::Terracotta | PotColour::Green)));
        for want in [PotColour::White, PotColour::Grey, PotColour::Blue] {
            assert!(c.contains(&want), "{want:?} never drawn");
        }
        let plain = l.iter().filter(|l| **l == LeafLook::Plain).count();
        assert!(
            plain * 2 > l.len() && plain < l.len(),
            "{plain} of {}",
            l.len()
        );
        assert_eq!(Style::from_name("holdout"), Some(Style::Holdout));
        assert_eq!(Style::from_name("standard"), Some(Style::Standard));
        assert_eq!(Style::from_name("Holdout"), None);
    }

    #[test]
    fn the_standard_style_is_the_plain_generator() {
        let a = generate_pallet(&mut ChaCha8Rng::seed_from_u64(5), "T", "dense");
        let b = generate_styled_pallet(
            &mut ChaCha8Rng::seed_from_u64(5),
            "T",
            "dense",
            Style::Standard,
        );
        assert_eq!(a, b);
        let c = generate_styled_pallet(
            &mut ChaCha8Rng::seed_from_u64(5),
            "T",
            "dense",
            Style::Holdout,
        );
        assert_ne!(a, c);
    }
}
