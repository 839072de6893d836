//! The measurements CSV: a header with `u1,u2,u3,y,z` (x optional), one
//! row per measurement, mm. Optional columns:
//!
//! | column | meaning |
//! | --- | --- |
//! | `x` | measured height (mm); adds k3 to the identified parameters |
//! | `point` | grid-point id (integer): visits of one point stay together in the held-out split |
//! | `visit` | visit number (integer, informative) |
//! | `dir1`, `dir2`, `dir3` | approach direction per actuator: +1 lengthening, -1 shortening, 0 unknown |
//! | `l1`, `l2` | raw two-wire lengths (mm); used when `y,z` are absent (or with raw-wire mode) |
//! | `y_true`, `z_true` | where the robot really was (simulations only): the report adds errors against them |
//!
//! The two-wire anchors come from options or from a comment line
//! `# anchors: Y1,Z1 Y2,Z2`.

use std::path::Path;

use serde::Serialize;

use super::table::{read_table, Table, TableError};
use super::two_wire::{TwoWire, TwoWireError};

/// One measurement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Measurement {
    /// The CSV line (1-based).
    pub line: u64,
    /// Grid-point id, when given.
    pub point: Option<i64>,
    /// Commands (revolutions).
    pub u: [f64; 3],
    /// Approach direction per actuator (+1, -1, or 0 unknown).
    pub dir: [f64; 3],
    /// Measured y (mm).
    pub y: f64,
    /// Measured z (mm).
    pub z: f64,
    /// Measured x (mm), when given.
    pub x: Option<f64>,
    /// Where the robot really was, (y, z) mm, in simulated data.
    pub truth: Option<[f64; 2]>,
    /// Raw wire lengths (mm), when given.
    pub wires: Option<[f64; 2]>,
}

/// A loaded measurement file.
#[derive(Debug, Clone)]
pub struct MeasurementSet {
    /// The file.
    pub path: String,
    /// The rows.
    pub rows: Vec<Measurement>,
    /// Whether any row has x.
    pub has_x: bool,
    /// Whether the direction columns are present.
    pub has_dirs: bool,
    /// Whether the truth columns are present.
    pub has_truth: bool,
    /// Whether (y, z) were computed from wire lengths.
    pub from_wires: bool,
    /// The two-wire geometry used, when wires were converted.
    pub two_wire: Option<TwoWire>,
}

/// Why a measurement file cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeasurementError {
    /// The table itself (file, header, a field that is not a number).
    #[error(transparent)]
    Table(#[from] TableError),
    /// A field has a number that makes no sense.
    #[error("{path}: line {line}: field {field}: {message}")]
    Field {
        /// The file.
        path: String,
        /// The line.
        line: u64,
        /// The column.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// Wire lengths that cannot be converted.
    #[error("{path}: line {line}: field l1/l2: {source}")]
    Wires {
        /// The file.
        path: String,
        /// The line.
        line: u64,
        /// The cause.
        source: TwoWireError,
    },
    /// Raw wires without anchors, or bad anchors.
    #[error("{path}: {message}")]
    Anchors {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// How to read a measurement file.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Two-wire anchors (override the file's `# anchors:` comment).
    pub anchors: Option<([f64; 2], [f64; 2])>,
    /// Use the wire lengths even when y, z are present.
    pub raw_wires: bool,
    /// A point inside the workspace (y, z), to choose the intersection side.
    pub workspace_point: [f64; 2],
}

const EXPECTED: &str = "u1,u2,u3,y,z (x optional), or u1,u2,u3,l1,l2 with anchors";

/// Read a measurements CSV.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<MeasurementSet, MeasurementError> {
    let probe = read_table(path, &[], &["label"], EXPECTED)?;
    let has_yz = probe.has_all(&["y", "z"]);
    let has_wires = probe.has_all(&["l1", "l2"]);
    let from_wires = has_wires && (opts.raw_wires || !has_yz);
    let mut required = vec!["u1", "u2", "u3"];
    if from_wires {
        required.extend(["l1", "l2"]);
    } else {
        required.extend(["y", "z"]);
    }
    let table = read_table(path, &required, &["label"], EXPECTED)?;
    from_table(&table, opts, from_wires)
}

fn from_table(
    t: &Table,
    opts: &LoadOptions,
    from_wires: bool,
) -> Result<MeasurementSet, MeasurementError> {
    let col = |n: &str| t.column(n);
    let ui = t.require(&["u1", "u2", "u3"], EXPECTED)?;
    let two_wire = if from_wires {
        let anchors = match opts.anchors {
            Some(a) => a,
            None => {
                let found = t
                    .comments
                    .iter()
                    .find_map(|c| TwoWire::parse_anchor_comment(c));
                match found {
                    Some(Ok(a)) => a,
                    Some(Err(message)) => {
                        return Err(MeasurementError::Anchors {
                            path: t.path.clone(),
                            message,
                        })
                    }
                    None => {
                        return Err(MeasurementError::Anchors {
                            path: t.path.clone(),
                            message: "wire lengths l1,l2 need the anchors: a comment `# anchors: Y1,Z1 Y2,Z2` or --anchor1/--anchor2".into(),
                        })
                    }
                }
            }
        };
        Some(
            TwoWire::new(anchors.0, anchors.1, opts.workspace_point).map_err(|e| {
                MeasurementError::Anchors {
                    path: t.path.clone(),
                    message: e.to_string(),
                }
            })?,
        )
    } else {
        None
    };
    let (yi, zi) = (col("y"), col("z"));
    let (l1i, l2i) = (col("l1"), col("l2"));
    let xi = col("x");
    let pi = col("point");
    let di = [col("dir1"), col("dir2"), col("dir3")];
    let (yti, zti) = (col("y_true"), col("z_true"));
    let has_dirs = di.iter().any(Option::is_some);
    let has_truth = yti.is_some() && zti.is_some();
    let mut rows = Vec::with_capacity(t.rows.len());
    let mut has_x = false;
    for (line, v) in &t.rows {
        let line = *line;
        let field_err = |field: &str, message: String| MeasurementError::Field {
            path: t.path.clone(),
            line,
            field: field.to_string(),
            message,
        };
        let u = [v[ui[0]], v[ui[1]], v[ui[2]]];
        let wires = match (l1i, l2i) {
            (Some(a), Some(b)) if v[a].is_finite() && v[b].is_finite() => Some([v[a], v[b]]),
            _ => None,
        };
        let (y, z) = if let Some(tw) = &two_wire {
            let w = wires.ok_or_else(|| field_err("l1", "empty".into()))?;
            let p = tw
                .point(w[0], w[1])
                .map_err(|source| MeasurementError::Wires {
                    path: t.path.clone(),
                    line,
                    source,
                })?;
            (p[0], p[1])
        } else {
            match (yi, zi) {
                (Some(a), Some(b)) => (v[a], v[b]),
                _ => return Err(field_err("y", "missing".into())),
            }
        };
        let x = xi.map(|i| v[i]).filter(|x| x.is_finite());
        has_x |= x.is_some();
        let point = match pi.map(|i| v[i]) {
            Some(p) if p.is_finite() => {
                if p.fract() != 0.0 || p.abs() > 1e15 {
                    return Err(field_err("point", format!("{p} is not an integer id")));
                }
                Some(p as i64)
            }
            _ => None,
        };
        let mut dir = [0.0; 3];
        for k in 0..3 {
            if let Some(i) = di[k] {
                let d = v[i];
                if d.is_nan() {
                    continue;
                }
                if ![-1.0, 0.0, 1.0].contains(&d) {
                    return Err(field_err(
                        &format!("dir{}", k + 1),
                        format!("{d} is not an approach direction (+1, -1 or 0)"),
                    ));
                }
                dir[k] = d;
            }
        }
        let truth = match (yti, zti) {
            (Some(a), Some(b)) if v[a].is_finite() && v[b].is_finite() => Some([v[a], v[b]]),
            _ => None,
        };
        rows.push(Measurement {
            line,
            point,
            u,
            dir,
            y,
            z,
            x,
            truth,
            wires,
        });
    }
    Ok(MeasurementSet {
        path: t.path.clone(),
        rows,
        has_x,
        has_dirs,
        has_truth,
        from_wires,
        two_wire,
    })
}

/// Write measurements as CSV (the simulator's output). `raw_wires` leaves
/// out y, z so that a reader must convert the wire lengths.
pub fn write_csv(
    path: &Path,
    rows: &[Measurement],
    two_wire: Option<&TwoWire>,
    raw_wires: bool,
    header_comments: &[String],
) -> std::io::Result<()> {
    use std::fmt::Write;
    let mut s = String::new();
    for c in header_comments {
        let _ = writeln!(s, "# {c}");
    }
    if let Some(tw) = two_wire {
        let _ = writeln!(s, "# {}", tw.anchor_comment());
    }
    let has_wires = rows.iter().all(|r| r.wires.is_some());
    let has_truth = rows.iter().all(|r| r.truth.is_some());
    let mut cols = vec!["point", "u1", "u2", "u3"];
    if !raw_wires {
        cols.extend(["y", "z"]);
    }
    if has_wires {
        cols.extend(["l1", "l2"]);
    }
    cols.extend(["dir1", "dir2", "dir3"]);
    if has_truth {
        cols.extend(["y_true", "z_true"]);
    }
    let _ = writeln!(s, "{}", cols.join(","));
    for r in rows {
        let mut f: Vec<String> = vec![
            r.point.map(|p| p.to_string()).unwrap_or_default(),
            format!("{}", r.u[0]),
            format!("{}", r.u[1]),
            format!("{}", r.u[2]),
        ];
        if !raw_wires {
            f.push(format!("{}", r.y));
            f.push(format!("{}", r.z));
        }
        if let (true, Some(w)) = (has_wires, r.wires) {
            f.push(format!("{}", w[0]));
            f.push(format!("{}", w[1]));
        }
        for d in r.dir {
            f.push(format!("{d}"));
        }
        if let (true, Some(t)) = (has_truth, r.truth) {
            f.push(format!("{}", t[0]));
            f.push(format!("{}", t[1]));
        }
        let _ = writeln!(s, "{}", f.join(","));
    }
    std::fs::write(path, s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::two_wire::DEFAULT_ANCHORS;

    fn opts() -> LoadOptions {
        LoadOptions {
            workspace_point: [0.0, 1000.0],
            ..Default::default()
        }
    }

    #[test]
    fn yz_and_wire_forms_agree() {
        let dir = tempfile::tempdir().unwrap();
        let tw = TwoWire::new(DEFAULT_ANCHORS.0, DEFAULT_ANCHORS.1, [0.0, 1000.0]).unwrap();
        let rows: Vec<Measurement> = (0..5)
            .map(|i| {
                let (y, z) = (-200.0 + 90.0 * i as f64, 400.0 + 300.0 * i as f64);
                Measurement {
                    line: 0,
                    point: Some(i),
                    u: [i as f64, 2.0, 3.0],
                    dir: [1.0, -1.0, 0.0],
                    y,
                    z,
                    x: None,
                    truth: Some([y, z]),
                    wires: Some(tw.lengths([y, z])),
                }
            })
            .collect();
        let a = dir.path().join("a.csv");
        write_csv(&a, &rows, Some(&tw), false, &["test".into()]).unwrap();
        let b = dir.path().join("b.csv");
        write_csv(&b, &rows, Some(&tw), true, &[]).unwrap();
        let sa = load(&a, &opts()).unwrap();
        let sb = load(&b, &opts()).unwrap();
        assert!(!sa.from_wires && sb.from_wires && sa.has_dirs && sa.has_truth);
        for (p, q) in sa.rows.iter().zip(&sb.rows) {
            assert!((p.y - q.y).abs() < 1e-3 && (p.z - q.z).abs() < 1e-3);
            assert_eq!(p.dir, [1.0, -1.0, 0.0]);
        }
        assert_eq!(sa.rows[0].line, 4);
    }

    #[test]
    fn bad_rows_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.csv");
        std::fs::write(&p, "u1,u2,u3,y,z,dir1\n1,2,3,4,5,1\n1,2,3,4,5,2\n").unwrap();
        let e = load(&p, &opts()).unwrap_err().to_string();
        assert!(
            e.contains("m.csv") && e.contains("line 3") && e.contains("dir1"),
            "{e}"
        );
        std::fs::write(&p, "u1,u2,u3,l1,l2\n1,2,3,4,5\n").unwrap();
        let e = load(&p, &opts()).unwrap_err().to_string();
        assert!(e.contains("anchors"), "{e}");
        std::fs::write(
            &p,
            "# anchors: -700,0 -700,1900\nu1,u2,u3,l1,l2\n1,2,3,4,5\n",
        )
        .unwrap();
        let e = load(&p, &opts()).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("l1"), "{e}");
        std::fs::write(&p, "u1,u2,u3,y\n1,2,3,4\n").unwrap();
        let e = load(&p, &opts()).unwrap_err().to_string();
        assert!(e.contains("\"z\""), "{e}");
    }
}
