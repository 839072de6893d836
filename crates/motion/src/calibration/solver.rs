//! The identification: weighted Levenberg-Marquardt on the column-scaled
//! Jacobian, solved through its SVD; a robust loss by iteratively
//! reweighted least squares; an identifiability check (condition number,
//! numerical rank, and the parameter combination a null-space vector names);
//! standard errors from the covariance at the solution.
//!
//! Residuals are `predicted - measured` in y, z (and x where measured).
//! Each column j of the Jacobian is divided by its norm D_j, so that the
//! step, the damping and the singular values are in comparable units
//! whatever the parameter (mm, mm/rev). The damped step for damping lambda
//! is `dq = -V diag(s / (s^2 + lambda)) U^T r_w` with `J_w = U S V^T`,
//! `J_w` the weighted scaled Jacobian, and the parameter step `dp = D^-1 dq`.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use super::measurements::Measurement;
use super::model::{CalibModel, Param};
use crate::kinematics::KinematicsError;
use crate::robot::ToolOffset;

/// The robust loss on each measurement's error distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Loss {
    /// Plain least squares.
    None,
    /// Huber: quadratic up to 3 sigma, linear beyond.
    Huber,
    /// Cauchy (Lorentzian): weights 1 / (1 + (e / 3 sigma)^2).
    Cauchy,
}

impl std::str::FromStr for Loss {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" | "l2" => Ok(Loss::None),
            "huber" => Ok(Loss::Huber),
            "cauchy" => Ok(Loss::Cauchy),
            other => Err(format!("unknown loss {other:?}: use none, huber or cauchy")),
        }
    }
}

/// Options of a fit.
#[derive(Debug, Clone)]
pub struct FitOptions {
    /// Robust loss.
    pub loss: Loss,
    /// The tool the measured point belongs to.
    pub tool: ToolOffset,
    /// Most Levenberg-Marquardt iterations per reweighting.
    pub max_iterations: usize,
    /// Singular values below this fraction of the largest count as zero.
    pub rank_tolerance: f64,
    /// Errors beyond this many robust sigmas are rejected as outliers
    /// (weight 0), with a robust loss.
    pub outlier_sigmas: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            loss: Loss::Huber,
            tool: ToolOffset::default(),
            max_iterations: 200,
            rank_tolerance: 1e-8,
            outlier_sigmas: 6.0,
        }
    }
}

/// Why a calibration cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Not enough measurements for the parameters.
    #[error("{have} measurements cannot identify {n} parameters ({names}): at least {need} are needed, a few dozen spread over the workspace are advised")]
    TooFew {
        /// Measurements given.
        have: usize,
        /// Minimum.
        need: usize,
        /// Parameters asked for.
        n: usize,
        /// Their names.
        names: String,
    },
    /// The data cannot tell some parameters apart.
    #[error("the measurements cannot identify {combination}: {hint} (scaled Jacobian condition number {condition:.3e}, numerical rank {rank} of {n}; null-space directions: {direction})")]
    Unidentifiable {
        /// The parameters involved, joined ("c0 and k1").
        combination: String,
        /// The parameters involved.
        params: Vec<String>,
        /// The null-space vector in scaled units, as text.
        direction: String,
        /// Why, in words, and what to measure.
        hint: String,
        /// Condition number.
        condition: f64,
        /// Numerical rank.
        rank: usize,
        /// Number of parameters.
        n: usize,
    },
    /// The model cannot be evaluated at a measurement.
    #[error("line {line}: the model cannot reach these commands: {source}")]
    Model {
        /// CSV line.
        line: u64,
        /// Cause.
        source: KinematicsError,
    },
}

/// The result of a fit.
#[derive(Debug, Clone)]
pub struct Fit {
    /// The identified model.
    pub model: CalibModel,
    /// Parameters identified, in order.
    pub params: Vec<Param>,
    /// Standard errors, in the order of `params`.
    pub std_errors: Vec<f64>,
    /// Singular values of the weighted, column-scaled Jacobian at the solution.
    pub singular_values: Vec<f64>,
    /// Their ratio, largest to smallest.
    pub condition_number: f64,
    /// Numerical rank.
    pub rank: usize,
    /// Levenberg-Marquardt iterations, summed over reweightings.
    pub iterations: usize,
    /// Reweighting rounds.
    pub reweightings: usize,
    /// Final weight of each measurement (0 for a rejected outlier).
    pub weights: Vec<f64>,
    /// Robust estimate of the per-axis measurement sigma (mm).
    pub sigma_mm: f64,
    /// Indices (into the fitted rows) of rejected outliers.
    pub outliers: Vec<usize>,
    /// Correlations above 0.95 between parameters, and other notes.
    pub warnings: Vec<String>,
}

/// Components per measurement: y, z, and x when measured.
fn dims(m: &Measurement) -> usize {
    if m.x.is_some() {
        3
    } else {
        2
    }
}

/// Residuals, Jacobian (empty unless asked for) and, per residual row, the
/// index of its measurement.
type Assembled = (DVector<f64>, DMatrix<f64>, Vec<usize>);

/// Residuals (predicted - measured) and the Jacobian over `rows`.
fn assemble(
    model: &CalibModel,
    rows: &[&Measurement],
    params: &[Param],
    tool: &ToolOffset,
    with_jacobian: bool,
) -> Result<Assembled, CalibrationError> {
    let m: usize = rows.iter().map(|r| dims(r)).sum();
    let n = params.len();
    let mut r = DVector::zeros(m);
    let mut j = DMatrix::zeros(if with_jacobian { m } else { 0 }, n);
    let mut owner = Vec::with_capacity(m);
    let mut k = 0;
    for (i, row) in rows.iter().enumerate() {
        let ps: &[Param] = if with_jacobian { params } else { &[] };
        let (p, cols) =
            model
                .predict(row.u, row.dir, tool, ps)
                .map_err(|source| CalibrationError::Model {
                    line: row.line,
                    source,
                })?;
        let mut comps = vec![(1usize, row.y), (2usize, row.z)];
        if let Some(x) = row.x {
            comps.push((0, x));
        }
        for (axis, meas) in comps {
            r[k] = p[axis] - meas;
            if with_jacobian {
                for (c, col) in cols.iter().enumerate() {
                    j[(k, c)] = col[axis];
                }
            }
            owner.push(i);
            k += 1;
        }
    }
    Ok((r, j, owner))
}

/// Singular values (descending) with the matching right singular vectors.
fn sorted_svd(a: &DMatrix<f64>) -> (Vec<f64>, Vec<DVector<f64>>, DMatrix<f64>, DMatrix<f64>) {
    let svd = a.clone().svd(true, true);
    let (u, vt) = (svd.u.unwrap_or_default(), svd.v_t.unwrap_or_default());
    let mut idx: Vec<usize> = (0..svd.singular_values.len()).collect();
    idx.sort_by(|&p, &q| svd.singular_values[q].total_cmp(&svd.singular_values[p]));
    let s: Vec<f64> = idx.iter().map(|&i| svd.singular_values[i]).collect();
    let v: Vec<DVector<f64>> = idx.iter().map(|&i| vt.row(i).transpose()).collect();
    let u_sorted = DMatrix::from_columns(
        &idx.iter()
            .map(|&i| u.column(i).into_owned())
            .collect::<Vec<_>>(),
    );
    let v_sorted = DMatrix::from_columns(&v);
    (s, v, u_sorted, v_sorted)
}

/// The identifiability of `params` from the Jacobian: singular values of
/// the column-scaled matrix, condition number, rank; an error naming the
/// parameters of each null-space direction when rank-deficient.
pub fn identifiability(
    j: &DMatrix<f64>,
    params: &[Param],
    rows: &[&Measurement],
    tol: f64,
) -> Result<(Vec<f64>, f64, usize), CalibrationError> {
    let n = params.len();
    let mut js = j.clone();
    for c in 0..n {
        let norm = js.column(c).norm();
        if norm < 1e-300 {
            return Err(unidentifiable(params, &[(c, 1.0)], rows, f64::INFINITY, 0));
        }
        js.column_mut(c).unscale_mut(norm);
    }
    let (s, v, _, _) = sorted_svd(&js);
    let smax = s.first().copied().unwrap_or(0.0);
    let smin = s.last().copied().unwrap_or(0.0);
    let cond = if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    };
    let rank = s.iter().filter(|&&x| x > smax * tol).count();
    if rank < n {
        // Every null-space direction (the singular vectors past the rank).
        let mut all: Vec<(usize, f64)> = Vec::new();
        let mut dirs = Vec::new();
        for dir in &v[rank..] {
            let mut comps: Vec<(usize, f64)> = (0..n).map(|c| (c, dir[c])).collect();
            let big = comps.iter().map(|c| c.1.abs()).fold(0.0, f64::max);
            comps.retain(|c| c.1.abs() >= 0.1 * big);
            comps.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
            for c in &comps {
                if !all.iter().any(|a| a.0 == c.0) {
                    all.push(*c);
                }
            }
            dirs.push(comps);
        }
        let mut err = unidentifiable(params, &all, rows, cond, rank);
        if let CalibrationError::Unidentifiable { direction, .. } = &mut err {
            *direction = dirs
                .iter()
                .map(|d| {
                    d.iter()
                        .map(|c| format!("{:+.3} {}", c.1, params[c.0].name()))
                        .collect::<Vec<_>>()
                        .join(" ")
                })
                .collect::<Vec<_>>()
                .join("; ");
        }
        return Err(err);
    }
    Ok((s, cond, rank))
}

fn unidentifiable(
    params: &[Param],
    comps: &[(usize, f64)],
    rows: &[&Measurement],
    condition: f64,
    rank: usize,
) -> CalibrationError {
    let names: Vec<String> = comps
        .iter()
        .map(|c| params[c.0].name().to_string())
        .collect();
    let combination = match names.len() {
        1 => names[0].clone(),
        2 => format!("{} and {} apart", names[0], names[1]),
        _ => format!(
            "{} and {} apart",
            names[..names.len() - 1].join(", "),
            names[names.len() - 1]
        ),
    };
    let direction = comps
        .iter()
        .map(|c| format!("{:+.3} {}", c.1, params[c.0].name()))
        .collect::<Vec<_>>()
        .join(" ");
    let involved: Vec<Param> = comps.iter().map(|c| params[c.0]).collect();
    let has = |p: Param| involved.contains(&p);
    let spread = |k: usize| {
        let (lo, hi) = rows
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |a, r| {
                (a.0.min(r.u[k]), a.1.max(r.u[k]))
            });
        (lo, hi)
    };
    let mut hints = Vec::new();
    for (k, (off, gain, bl)) in [
        (Param::C0, Param::K1, Param::Backlash1),
        (Param::F0, Param::K2, Param::Backlash2),
        (Param::Z0, Param::K3, Param::Backlash3),
    ]
    .iter()
    .enumerate()
    {
        let (lo, hi) = spread(k);
        if has(*gain) && (has(*off) || involved.len() == 1) && hi - lo < 1e-9 {
            hints.push(format!(
                "every measurement has u{} = {lo}: vary u{} to tell {} from {}{}",
                k + 1,
                k + 1,
                gain.name(),
                off.name(),
                match k {
                    0 => " (with d1 fixed, c0, k1 and z0 all shift z alike)",
                    1 => " (with theta2 fixed, f0 and k2 only shift the angle, like y0 and z0 shift the point)",
                    _ => "",
                }
            ));
        }
        if has(*bl) {
            let signs: Vec<f64> = rows.iter().map(|r| r.dir[k]).collect();
            let plus = signs.iter().any(|&s| s > 0.0);
            let minus = signs.iter().any(|&s| s < 0.0);
            if !(plus && minus) {
                hints.push(format!(
                    "actuator {} is approached from one side only (dir{} never {}): backlash{} acts like an offset",
                    k + 1,
                    k + 1,
                    if plus { "-1" } else { "+1" },
                    k + 1
                ));
            }
        }
    }
    if hints.is_empty() {
        hints.push(
            "their effects on the measured points are proportional: spread the points over the whole u1 and u2 range"
                .into(),
        );
    }
    CalibrationError::Unidentifiable {
        combination,
        params: names,
        direction,
        hint: hints.join("; "),
        condition,
        rank,
        n: params.len(),
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Per-measurement error distances from the residual vector.
fn point_errors(r: &DVector<f64>, owner: &[usize], count: usize) -> Vec<f64> {
    let mut e = vec![0.0; count];
    for (k, &i) in owner.iter().enumerate() {
        e[i] += r[k] * r[k];
    }
    e.iter().map(|v| v.sqrt()).collect()
}

/// Robust sigma per axis from the median error distance (Rayleigh median
/// for 2 components, Maxwell for 3).
fn robust_sigma(errors: &[f64], rows: &[&Measurement]) -> f64 {
    let mut e = errors.to_vec();
    let three = rows.iter().filter(|r| r.x.is_some()).count() * 2 > rows.len();
    let factor = if three { 1.5382 } else { 1.1774 };
    (median(&mut e) / factor).max(1e-9)
}

fn weights_for(errors: &[f64], sigma: f64, opts: &FitOptions) -> (Vec<f64>, Vec<usize>) {
    let c = 3.0 * sigma;
    let mut out = Vec::new();
    let w = errors
        .iter()
        .enumerate()
        .map(|(i, &e)| {
            if opts.loss != Loss::None && e > opts.outlier_sigmas * sigma {
                out.push(i);
                return 0.0;
            }
            match opts.loss {
                Loss::None => 1.0,
                Loss::Huber => {
                    if e <= c {
                        1.0
                    } else {
                        c / e
                    }
                }
                Loss::Cauchy => 1.0 / (1.0 + (e / c).powi(2)),
            }
        })
        .collect();
    (w, out)
}

fn weighted(
    r: &DVector<f64>,
    j: &DMatrix<f64>,
    owner: &[usize],
    w: &[f64],
) -> (DVector<f64>, DMatrix<f64>) {
    let mut rw = r.clone();
    let mut jw = j.clone();
    for (k, &i) in owner.iter().enumerate() {
        let s = w[i].sqrt();
        rw[k] *= s;
        if jw.nrows() > 0 {
            jw.row_mut(k).scale_mut(s);
        }
    }
    (rw, jw)
}

/// Fit `params` to `rows`, starting from `start`.
pub fn fit(
    rows: &[&Measurement],
    start: &CalibModel,
    params: &[Param],
    opts: &FitOptions,
) -> Result<Fit, CalibrationError> {
    let n = params.len();
    let need = n.max(4);
    let comps: usize = rows.iter().map(|r| dims(r)).sum();
    if rows.len() < need || comps <= n {
        return Err(CalibrationError::TooFew {
            have: rows.len(),
            need,
            n,
            names: params
                .iter()
                .map(|p| p.name())
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let tool = &opts.tool;
    let mut model = start.clone();
    let (r0, j0, owner) = assemble(&model, rows, params, tool, true)?;
    identifiability(&j0, params, rows, opts.rank_tolerance)?;
    // Column scales, fixed at the start (Marquardt scaling).
    let scale: Vec<f64> = (0..n).map(|c| j0.column(c).norm().max(1e-300)).collect();
    let mut weights = vec![1.0; rows.len()];
    let mut outliers = Vec::new();
    let mut sigma = robust_sigma(&point_errors(&r0, &owner, rows.len()), rows);
    let mut iterations = 0;
    let mut reweightings = 0;
    let rounds = if opts.loss == Loss::None { 1 } else { 30 };
    for round in 0..rounds {
        reweightings = round + 1;
        iterations += lm(&mut model, rows, params, tool, &weights, &scale, opts)?;
        if opts.loss == Loss::None {
            break;
        }
        let (r, _, owner) = assemble(&model, rows, params, tool, false)?;
        let errors = point_errors(&r, &owner, rows.len());
        // The robust sigma from the inliers' errors.
        sigma = robust_sigma(&errors, rows);
        let (w, out) = weights_for(&errors, sigma, opts);
        let change = w
            .iter()
            .zip(&weights)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        weights = w;
        outliers = out;
        if change < 1e-6 {
            break;
        }
    }
    // Statistics at the solution.
    let (r, j, owner) = assemble(&model, rows, params, tool, true)?;
    let kept: Vec<&Measurement> = rows
        .iter()
        .zip(&weights)
        .filter(|(_, &w)| w > 0.0)
        .map(|(r, _)| *r)
        .collect();
    let (rw, jw) = weighted(&r, &j, &owner, &weights);
    let mut jws = jw.clone();
    for (c, s) in scale.iter().enumerate() {
        jws.column_mut(c).unscale_mut(*s);
    }
    let (sv, cond, rank) = identifiability(&jws, params, &kept, opts.rank_tolerance)?;
    let comps_kept: usize = kept.iter().map(|r| dims(r)).sum();
    let dof = comps_kept.saturating_sub(n).max(1) as f64;
    let wsum: f64 = rows
        .iter()
        .zip(&weights)
        .map(|(r, w)| w * dims(r) as f64)
        .sum::<f64>()
        .max(1e-300);
    // Weighted residual variance, normalised so that unit weights give s^2.
    let s2 = rw.norm_squared() / dof * (comps_kept as f64 / wsum);
    let (s, _, _, v) = sorted_svd(&jws);
    let mut std_errors = vec![0.0; n];
    for (c, se) in std_errors.iter_mut().enumerate() {
        let mut acc = 0.0;
        for (k, sk) in s.iter().enumerate() {
            if *sk > 0.0 {
                acc += (v[(c, k)] / sk).powi(2);
            }
        }
        *se = (s2 * acc).sqrt() / scale[c];
    }
    // Strong correlations, as warnings.
    let mut warnings = Vec::new();
    let mut cov = DMatrix::zeros(n, n);
    for a in 0..n {
        for b in 0..n {
            let mut acc = 0.0;
            for (k, sk) in s.iter().enumerate() {
                if *sk > 0.0 {
                    acc += v[(a, k)] * v[(b, k)] / (sk * sk);
                }
            }
            cov[(a, b)] = acc;
        }
    }
    for a in 0..n {
        for b in a + 1..n {
            let rho = cov[(a, b)] / (cov[(a, a)] * cov[(b, b)]).sqrt();
            if rho.abs() > 0.98 {
                warnings.push(format!(
                    "{} and {} are strongly correlated (rho = {rho:+.3}): their individual values are uncertain, their combined effect is not",
                    params[a].name(),
                    params[b].name()
                ));
            }
        }
    }
    if cond > 1e5 {
        warnings.push(format!(
            "the scaled Jacobian's condition number is {cond:.2e}: the data barely separate some parameters"
        ));
    }
    Ok(Fit {
        model,
        params: params.to_vec(),
        std_errors,
        singular_values: sv,
        condition_number: cond,
        rank,
        iterations,
        reweightings,
        weights,
        sigma_mm: sigma,
        outliers,
        warnings,
    })
}

/// Weighted cost at a model, or None when the model cannot be evaluated.
fn cost(
    model: &CalibModel,
    rows: &[&Measurement],
    params: &[Param],
    tool: &ToolOffset,
    w: &[f64],
) -> Option<f64> {
    let (r, _, owner) = assemble(model, rows, params, tool, false).ok()?;
    Some(
        owner
            .iter()
            .enumerate()
            .map(|(k, &i)| w[i] * r[k] * r[k])
            .sum(),
    )
}

/// Levenberg-Marquardt at fixed weights; returns the iterations used.
fn lm(
    model: &mut CalibModel,
    rows: &[&Measurement],
    params: &[Param],
    tool: &ToolOffset,
    w: &[f64],
    scale: &[f64],
    opts: &FitOptions,
) -> Result<usize, CalibrationError> {
    let n = params.len();
    let mut lambda: Option<f64> = None;
    let mut current = cost(model, rows, params, tool, w).unwrap_or(f64::INFINITY);
    for it in 0..opts.max_iterations {
        let (r, j, owner) = assemble(model, rows, params, tool, true)?;
        let (rw, mut jw) = weighted(&r, &j, &owner, w);
        for (c, s) in scale.iter().enumerate() {
            jw.column_mut(c).unscale_mut(*s);
        }
        let (s, _, u, v) = sorted_svd(&jw);
        let g = u.transpose() * &rw;
        let smax = s.first().copied().unwrap_or(0.0);
        let lam = lambda.get_or_insert(1e-3 * smax * smax);
        let mut accepted = false;
        for _ in 0..40 {
            let mut dq = DVector::zeros(n);
            for (k, sk) in s.iter().enumerate() {
                if *sk > smax * 1e-14 {
                    let f = sk / (sk * sk + *lam);
                    dq -= v.column(k) * (f * g[k]);
                }
            }
            let mut trial = model.clone();
            for (c, p) in params.iter().enumerate() {
                trial.set(*p, model.get(*p) + dq[c] / scale[c]);
            }
            let valid = trial.robot.validate().is_ok();
            let new = if valid {
                cost(&trial, rows, params, tool, w)
            } else {
                None
            };
            match new {
                Some(c) if c <= current => {
                    let rel = (current - c) / current.max(1e-300);
                    let step = dq.norm();
                    *model = trial;
                    current = c;
                    *lam = (*lam / 3.0).max(1e-20 * smax * smax);
                    accepted = true;
                    if rel < 1e-14 || step < 1e-13 {
                        return Ok(it + 1);
                    }
                    break;
                }
                _ => *lam *= 4.0,
            }
        }
        if !accepted {
            // No step lowers the cost: at a minimum to round-off.
            return Ok(it + 1);
        }
    }
    Ok(opts.max_iterations)
}

/// Error distances (mm) of a model against measurements: y, z and x
/// where measured. None where the model cannot be evaluated.
pub fn errors(model: &CalibModel, rows: &[&Measurement], tool: &ToolOffset) -> Vec<Option<f64>> {
    rows.iter()
        .map(|m| {
            model.predict(m.u, m.dir, tool, &[]).ok().map(|(p, _)| {
                let mut e2 = (p[1] - m.y).powi(2) + (p[2] - m.z).powi(2);
                if let Some(x) = m.x {
                    e2 += (p[0] - x).powi(2);
                }
                e2.sqrt()
            })
        })
        .collect()
}

/// Error distances (mm, y-z plane) of a model against the true positions,
/// for rows that carry them.
pub fn truth_errors(
    model: &CalibModel,
    rows: &[&Measurement],
    tool: &ToolOffset,
) -> Vec<Option<f64>> {
    rows.iter()
        .map(|m| {
            let t = m.truth?;
            model
                .predict(m.u, m.dir, tool, &[])
                .ok()
                .map(|(p, _)| (p[1] - t[0]).hypot(p[2] - t[1]))
        })
        .collect()
}
