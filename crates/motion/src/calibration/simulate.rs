//! The paper's calibration experiment, simulated: a "true" robot perturbed
//! from nominal, about 100 grid points on the horizontal plane, each
//! reached several times from different sides, the end-effector measured
//! by the two-wire system.
//!
//! The controller believes the nominal model: a target (y, z) becomes
//! commands through the nominal IK, and the encoders/potentiometers bring
//! the actuators exactly to those commands. Where the arm really goes is
//! the true robot's chain with backlash: each actuator's nut lags half its
//! dead band behind the screw, against the direction of the last motion
//! (which depends on the starting point of the visit). The wire lengths
//! from the true position get Gaussian noise and are converted back to
//! (y, z) as the real instrument does.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::measurements::Measurement;
use super::model::CalibModel;
use super::two_wire::{TwoWire, TwoWireError, DEFAULT_ANCHORS};
use crate::kinematics::{KinematicsError, Position};
use crate::robot::{RobotModel, ToolOffset};

/// Why a simulation cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulateError {
    /// An option is out of range.
    #[error("{0}")]
    Option(String),
    /// The robot cannot reach the grid.
    #[error("grid point ({y:.1}, {z:.1}) mm: {source}")]
    Reach {
        /// y of the point.
        y: f64,
        /// z of the point.
        z: f64,
        /// Cause.
        source: KinematicsError,
    },
    /// The anchors are unusable.
    #[error(transparent)]
    Wires(#[from] TwoWireError),
}

/// Settings of the simulated experiment.
#[derive(Debug, Clone)]
pub struct SimulateOptions {
    /// Random seed (perturbation, starts, noise).
    pub seed: u64,
    /// Standard deviation of each wire-length reading (mm).
    pub noise_mm: f64,
    /// Mean dead band per actuator (mm of actuator length); each is drawn
    /// within +-25 % of it.
    pub backlash_mm: [f64; 3],
    /// Largest per-axis error of the nominal model over the grid that the
    /// geometric perturbation is scaled to (mm; the paper's +-26 mm class).
    pub error_class_mm: f64,
    /// Grid points along y and along z.
    pub grid: [usize; 2],
    /// Visits per point, from different sides.
    pub visits: usize,
    /// Command u3 of the measuring height.
    pub u3: f64,
    /// Grid extent along y (mm).
    pub y_span: [f64; 2],
    /// Grid extent along z (mm).
    pub z_span: [f64; 2],
    /// Two-wire anchors (y, z).
    pub anchors: ([f64; 2], [f64; 2]),
    /// Gross measurement errors to add (a wire that slipped), count.
    pub outliers: usize,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            noise_mm: 0.5,
            backlash_mm: [0.4, 0.4, 0.2],
            error_class_mm: 26.0,
            grid: [10, 10],
            visits: 4,
            u3: 50.0,
            y_span: [-250.0, 250.0],
            z_span: [350.0, 1850.0],
            anchors: DEFAULT_ANCHORS,
            outliers: 0,
        }
    }
}

/// A simulated experiment.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// The true robot (with its backlash).
    pub truth: CalibModel,
    /// The measurements.
    pub rows: Vec<Measurement>,
    /// The instrument.
    pub two_wire: TwoWire,
}

/// The true robot: nominal with every identified parameter perturbed in a
/// random (seeded) direction, scaled so that the nominal model's largest
/// per-axis error over the grid (before backlash and noise) is
/// `error_class_mm` (the paper reports errors within +-26 mm), and a dead
/// band per actuator.
pub fn perturbed_truth(
    nominal: &RobotModel,
    tool: &ToolOffset,
    opts: &SimulateOptions,
) -> Result<CalibModel, SimulateError> {
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x7275_7468);
    // A random direction, in the units of each parameter's typical error.
    let mut pm = |half: f64| rng.gen_range(-half..=half);
    let delta = [
        pm(4.0),
        pm(8.0),
        pm(8.0),
        pm(3.0),
        pm(0.004),
        pm(0.004),
        pm(3.0),
    ];
    let apply = |scale: f64| {
        let mut r = nominal.clone();
        r.a2 += scale * delta[0];
        r.y0 += scale * delta[1];
        r.z0 += scale * delta[2];
        r.c0 += scale * delta[3];
        r.k1 *= 1.0 + scale * delta[4];
        r.k2 *= 1.0 + scale * delta[5];
        r.f0 += scale * delta[6];
        r
    };
    let targets = grid_commands(nominal, tool, opts)?;
    let worst = |r: &RobotModel| -> Result<f64, SimulateError> {
        let mut w: f64 = 0.0;
        for (y, z, u) in &targets {
            let p = r
                .fk_unchecked(*u, tool)
                .map_err(|source| SimulateError::Reach {
                    y: *y,
                    z: *z,
                    source,
                })?;
            w = w
                .max((p.position.y - y).abs())
                .max((p.position.z - z).abs());
        }
        Ok(w)
    };
    // The errors are nearly linear in the perturbation: two secant steps.
    let mut scale = 1.0;
    if opts.error_class_mm > 0.0 {
        for _ in 0..3 {
            let w = worst(&apply(scale))?;
            if w <= 1e-12 {
                break;
            }
            scale *= opts.error_class_mm / w;
        }
    } else {
        scale = 0.0;
    }
    let mut backlash = [0.0; 3];
    for (b, mean) in backlash.iter_mut().zip(opts.backlash_mm) {
        *b = mean * rng.gen_range(0.75..=1.25);
    }
    Ok(CalibModel {
        robot: apply(scale),
        backlash,
    })
}

/// The grid's targets (y, z) and their nominal commands.
fn grid_commands(
    nominal: &RobotModel,
    tool: &ToolOffset,
    opts: &SimulateOptions,
) -> Result<Vec<(f64, f64, [f64; 3])>, SimulateError> {
    if opts.grid[0] < 2 || opts.grid[1] < 2 {
        return Err(SimulateError::Option(
            "the grid needs at least 2 x 2 points".into(),
        ));
    }
    let x = nominal
        .fk([nominal.u_min[0], nominal.u_min[1], opts.u3], tool)
        .map(|p| p.position.x)
        .map_err(|source| SimulateError::Reach {
            y: 0.0,
            z: 0.0,
            source,
        })?;
    let mut out = Vec::new();
    for iz in 0..opts.grid[1] {
        for iy in 0..opts.grid[0] {
            let y = lerp(opts.y_span, iy, opts.grid[0]);
            let z = lerp(opts.z_span, iz, opts.grid[1]);
            let pose = nominal
                .ik(&Position::new(x, y, z), tool)
                .map_err(|source| SimulateError::Reach { y, z, source })?;
            out.push((y, z, pose.commands.0));
        }
    }
    Ok(out)
}

/// Run the experiment on `truth`, commanding through `nominal`.
pub fn simulate(
    nominal: &RobotModel,
    truth: &CalibModel,
    tool: &ToolOffset,
    opts: &SimulateOptions,
) -> Result<Simulation, SimulateError> {
    if !(opts.noise_mm.is_finite() && opts.noise_mm >= 0.0) {
        return Err(SimulateError::Option(format!(
            "--noise-mm must be >= 0, got {}",
            opts.noise_mm
        )));
    }
    if opts.grid[0] < 2 || opts.grid[1] < 2 || opts.visits == 0 {
        return Err(SimulateError::Option(
            "the grid needs at least 2 x 2 points and 1 visit each".into(),
        ));
    }
    if opts.backlash_mm.iter().any(|b| !b.is_finite() || *b < 0.0) {
        return Err(SimulateError::Option("--backlash-mm must be >= 0".into()));
    }
    let centre = nominal
        .fk(
            [
                0.5 * (nominal.u_min[0] + nominal.u_max[0]),
                0.5 * (nominal.u_min[1] + nominal.u_max[1]),
                nominal.u_min[2],
            ],
            tool,
        )
        .map(|p| [p.position.y, p.position.z])
        .unwrap_or([0.0, 1000.0]);
    let tw = TwoWire::new(opts.anchors.0, opts.anchors.1, centre)?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let noise = Normal::new(0.0, opts.noise_mm.max(1e-300))
        .map_err(|e| SimulateError::Option(e.to_string()))?;
    let combos = [[1.0, 1.0], [-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0]];
    let mut rows = Vec::new();
    for (point, (y, z, u)) in grid_commands(nominal, tool, opts)?.into_iter().enumerate() {
        let point = point as i64;
        for v in 0..opts.visits {
            let want = combos[(v + point as usize) % 4];
            let mut dir = [0.0; 3];
            for k in 0..3 {
                let s = if k < 2 {
                    want[k]
                } else if rng.gen_bool(0.5) {
                    1.0
                } else {
                    -1.0
                };
                // Start on the wanted side if the box allows it.
                let d = rng.gen_range(3.0..20.0);
                let start_wanted = u[k] - s * d;
                let inside = start_wanted >= nominal.u_min[k] && start_wanted <= nominal.u_max[k];
                let s = if inside { s } else { -s };
                dir[k] = s;
            }
            let (p, _) = truth
                .predict(u, dir, tool, &[])
                .map_err(|source| SimulateError::Reach { y, z, source })?;
            let actual = [p[1], p[2]];
            let mut l = tw.lengths(actual);
            if opts.noise_mm > 0.0 {
                l[0] += noise.sample(&mut rng);
                l[1] += noise.sample(&mut rng);
            }
            let m = tw.point(l[0], l[1])?;
            rows.push(Measurement {
                line: 0,
                point: Some(point),
                u,
                dir,
                y: m[0],
                z: m[1],
                x: None,
                truth: Some(actual),
                wires: Some(l),
            });
        }
    }
    // Gross errors: a wire that slipped by 10-30 mm.
    let n = rows.len();
    for _ in 0..opts.outliers.min(n) {
        let i = rng.gen_range(0..n);
        let r = &mut rows[i];
        if let Some(mut l) = r.wires {
            let which = rng.gen_range(0..2);
            l[which] += rng.gen_range(10.0..30.0) * if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
            if let Ok(m) = tw.point(l[0], l[1]) {
                r.y = m[0];
                r.z = m[1];
                r.wires = Some(l);
            }
        }
    }
    Ok(Simulation {
        truth: truth.clone(),
        rows,
        two_wire: tw,
    })
}

fn lerp(span: [f64; 2], i: usize, n: usize) -> f64 {
    span[0] + (span[1] - span[0]) * i as f64 / (n - 1) as f64
}
