//! The truth file: what the simulated tools physically applied to each
//! plant. Contract (exact, extended with extra fields):
//!
//! ```json
//! {"plants":[{"id":..,"pallet":..,"position":{"x":..,"y":..,"z":..},
//!   "treatments":{"spray":N,"fertilise":N},
//!   "spray_ms_under_canopy":..,"fertiliser_g":..}]}
//! ```
//!
//! A treatment is one visit of the tool to that plant with the valve
//! opened (spray) or the dispenser turned (fertilise). The file is
//! rewritten atomically (temp file, fsync, rename, fsync of the directory)
//! by a background thread, so the real-time loop never waits on the disk.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};

use serde::{Deserialize, Serialize};

use crate::kinematics::Position;
use crate::scenario::Scenario;

/// Treatment counts of one plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Treatments {
    /// Visits with the spray valve opened under the canopy.
    pub spray: u32,
    /// Visits with the dispenser turned over the pot.
    pub fertilise: u32,
}

/// The truth about one plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantTruth {
    /// Plant id (the scenario's pot id).
    pub id: String,
    /// Pallet id.
    pub pallet: String,
    /// Pot centre at rim height with its pallet in place (base frame, mm).
    pub position: Position,
    /// Treatment counts.
    pub treatments: Treatments,
    /// Time the valve was open with the sprayer under this canopy (ms).
    pub spray_ms_under_canopy: f64,
    /// Fertiliser that landed in this pot (g).
    pub fertiliser_g: f64,
    /// Liquid sprayed under this canopy (ml).
    #[serde(default)]
    pub spray_ml: f64,
}

/// The whole truth file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Truth {
    /// Every plant of the scenario (and any from an earlier file).
    pub plants: Vec<PlantTruth>,
    /// Valve-open time with the sprayer under no canopy (ms).
    #[serde(default)]
    pub spray_ms_off_target: f64,
    /// Fertiliser that landed in no plant's pot (g).
    #[serde(default)]
    pub fertiliser_spilled_g: f64,
}

/// Why a truth file cannot be used or written.
#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    /// Not readable.
    #[error("cannot read truth file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Not valid JSON of the contract.
    #[error("truth file {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// Parser message with line and column.
        message: String,
    },
    /// Not writable.
    #[error("cannot write truth file {path}: {source}")]
    Write {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

impl Truth {
    /// A fresh truth for every plant of a scenario (empty pots are not plants).
    pub fn for_scenario(s: &Scenario) -> Self {
        let mut plants = Vec::new();
        for i in 0..s.pallets.len() {
            for p in s.placed(i) {
                if p.pot.plant.is_some() {
                    plants.push(PlantTruth {
                        id: p.pot.id.clone(),
                        pallet: p.pallet.to_string(),
                        position: p.rim_centre,
                        treatments: Treatments::default(),
                        spray_ms_under_canopy: 0.0,
                        fertiliser_g: 0.0,
                        spray_ml: 0.0,
                    });
                }
            }
        }
        Self {
            plants,
            ..Self::default()
        }
    }

    /// Read a truth file.
    pub fn load(path: &Path) -> Result<Self, TruthError> {
        let text = std::fs::read_to_string(path).map_err(|source| TruthError::Read {
            path: path.display().to_string(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| TruthError::Parse {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// Continue from an earlier truth: counts of plants present in both are
    /// taken from `earlier`; plants only in `earlier` are kept (nothing is lost).
    pub fn merge_earlier(&mut self, earlier: Truth) {
        self.spray_ms_off_target += earlier.spray_ms_off_target;
        self.fertiliser_spilled_g += earlier.fertiliser_spilled_g;
        for old in earlier.plants {
            match self.plants.iter_mut().find(|p| p.id == old.id) {
                Some(p) => {
                    p.treatments = old.treatments;
                    p.spray_ms_under_canopy = old.spray_ms_under_canopy;
                    p.fertiliser_g = old.fertiliser_g;
                    p.spray_ml = old.spray_ml;
                }
                None => self.plants.push(old),
            }
        }
    }

    /// The plant with this id.
    pub fn plant(&self, id: &str) -> Option<&PlantTruth> {
        self.plants.iter().find(|p| p.id == id)
    }

    /// Write atomically: temp file beside it, fsync, rename, fsync the directory.
    pub fn write_atomic(&self, path: &Path) -> Result<(), TruthError> {
        let err = |source| TruthError::Write {
            path: path.display().to_string(),
            source,
        };
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "truth.json".into());
        let tmp = dir.join(format!(".{name}.tmp"));
        let text = serde_json::to_string_pretty(self).map_err(|e| err(e.into()))?;
        {
            let mut f = std::fs::File::create(&tmp).map_err(err)?;
            f.write_all(text.as_bytes()).map_err(err)?;
            f.write_all(b"\n").map_err(err)?;
            f.sync_all().map_err(err)?;
        }
        std::fs::rename(&tmp, path).map_err(err)?;
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

#[derive(Default)]
struct WriterState {
    pending: Option<Truth>,
    written: u64,
    submitted: u64,
    error: Option<String>,
    stop: bool,
}

/// A background writer of the truth file: `submit` hands over the latest
/// snapshot (older unwritten ones are superseded), `flush` waits until the
/// latest is on disk.
pub struct TruthWriter {
    path: PathBuf,
    shared: Arc<(Mutex<WriterState>, Condvar)>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl TruthWriter {
    /// Start the writer for `path`.
    pub fn start(path: PathBuf) -> Self {
        let shared = Arc::new((Mutex::new(WriterState::default()), Condvar::new()));
        let s2 = Arc::clone(&shared);
        let p2 = path.clone();
        let thread = std::thread::Builder::new()
            .name("truth-writer".into())
            .spawn(move || writer_loop(&p2, &s2))
            .ok();
        Self {
            path,
            shared,
            thread,
        }
    }

    /// The file written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Hand over a snapshot to write.
    pub fn submit(&self, t: Truth) {
        let (m, c) = &*self.shared;
        if let Ok(mut g) = m.lock() {
            g.pending = Some(t);
            g.submitted += 1;
            c.notify_all();
        }
    }

    /// Wait until every submitted snapshot is written; the last write error, if any.
    pub fn flush(&self) -> Result<(), String> {
        let (m, c) = &*self.shared;
        let Ok(mut g) = m.lock() else {
            return Err("truth writer poisoned".into());
        };
        while g.written < g.submitted && g.error.is_none() && self.thread.is_some() {
            g = match c.wait(g) {
                Ok(g) => g,
                Err(_) => return Err("truth writer poisoned".into()),
            };
        }
        match g.error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl Drop for TruthWriter {
    fn drop(&mut self) {
        let _ = self.flush();
        let (m, c) = &*self.shared;
        if let Ok(mut g) = m.lock() {
            g.stop = true;
            c.notify_all();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn writer_loop(path: &Path, shared: &(Mutex<WriterState>, Condvar)) {
    let (m, c) = shared;
    loop {
        let (snap, upto) = {
            let Ok(mut g) = m.lock() else { return };
            while g.pending.is_none() && !g.stop {
                g = match c.wait(g) {
                    Ok(g) => g,
                    Err(_) => return,
                };
            }
            if g.pending.is_none() && g.stop {
                return;
            }
            (g.pending.take(), g.submitted)
        };
        let res = snap.map(|t| t.write_atomic(path)).unwrap_or(Ok(()));
        let Ok(mut g) = m.lock() else { return };
        if let Err(e) = res {
            tracing::error!("{e}");
            g.error = Some(e.to_string());
        }
        g.written = upto;
        c.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresh_truth_lists_every_plant_and_follows_the_contract() {
        let s = Scenario::builtin();
        let t = Truth::for_scenario(&s);
        let n: usize = s
            .pallets
            .iter()
            .map(|p| p.pots.iter().filter(|q| q.plant.is_some()).count())
            .sum();
        assert_eq!(t.plants.len(), n);
        let v: serde_json::Value = serde_json::to_value(&t).unwrap();
        let p = &v["plants"][0];
        for k in [
            "id",
            "pallet",
            "position",
            "treatments",
            "spray_ms_under_canopy",
            "fertiliser_g",
        ] {
            assert!(p.get(k).is_some(), "missing {k}");
        }
        assert!(p["position"]["x"].is_number());
        assert!(p["treatments"]["spray"].is_u64());
        assert!(p["treatments"]["fertilise"].is_u64());
    }

    #[test]
    fn atomic_write_replaces_the_file_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("truth.json");
        let mut t = Truth::for_scenario(&Scenario::builtin());
        t.write_atomic(&path).unwrap();
        t.plants[0].treatments.spray = 3;
        t.write_atomic(&path).unwrap();
        let back = Truth::load(&path).unwrap();
        assert_eq!(back, t);
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }

    #[test]
    fn merge_keeps_earlier_counts_and_unknown_plants() {
        let s = Scenario::builtin();
        let mut earlier = Truth::for_scenario(&s);
        earlier.plants[2].treatments.fertilise = 2;
        earlier.plants[2].fertiliser_g = 4.5;
        earlier.plants.push(PlantTruth {
            id: "OLD-1".into(),
            ..earlier.plants[0].clone()
        });
        let mut t = Truth::for_scenario(&s);
        t.merge_earlier(earlier.clone());
        assert_eq!(t.plants[2].treatments.fertilise, 2);
        assert_eq!(t.plants[2].fertiliser_g, 4.5);
        assert!(t.plant("OLD-1").is_some());
    }

    #[test]
    fn bad_truth_file_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.json");
        std::fs::write(&path, "{\"plants\": [1]}").unwrap();
        let e = Truth::load(&path).unwrap_err().to_string();
        assert!(e.contains("t.json") && e.contains("line"), "{e}");
    }

    #[test]
    fn writer_thread_writes_the_latest_snapshot() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("truth.json");
        let w = TruthWriter::start(path.clone());
        let mut t = Truth::for_scenario(&Scenario::builtin());
        for k in 0..20 {
            t.plants[0].treatments.spray = k;
            w.submit(t.clone());
        }
        w.flush().unwrap();
        assert_eq!(Truth::load(&path).unwrap().plants[0].treatments.spray, 19);
    }
}
