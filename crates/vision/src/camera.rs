//! Cameras behind one trait, chosen by URI:
//!
//! - `fixtures:DIR`: recorded images (`*.jpg`/`*.png`) with their sidecar
//!   ground truth (`same stem.json`); the mock camera, cycling through the
//!   images in name order, or by index ([`FixturesCamera::frame`]);
//! - `sim` or `sim:SCENARIO.json`: renders the scenario's pallet in place
//!   from the pose of link 2 given to [`Camera::grab`] (robot commands),
//!   laser on or off, with the renderer that made the fixtures;
//! - `v4l2:N` (a V4L2 device number) or a stream URL (`rtsp://`,
//!   `http://`, `https://`, `file:`): OpenCV `VideoCapture`.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use image::RgbImage;
use serra_motion::scenario::Scenario;
use serra_motion::RobotModel;

use crate::camera_model::CameraModel;
use crate::ground_truth::{Conditions, GroundTruth};
use crate::render::{self, RenderRequest};

/// Why a camera cannot be opened or cannot deliver a frame.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// The URI names no known camera kind.
    #[error("camera URI {uri:?}: {reason}")]
    BadUri {
        /// The URI.
        uri: String,
        /// What is wrong.
        reason: String,
    },
    /// A fixtures directory or file problem.
    #[error("camera {uri}: {message}")]
    Fixtures {
        /// The URI.
        uri: String,
        /// What is wrong.
        message: String,
    },
    /// The device or stream cannot be opened or read.
    #[error("camera {uri}: {message}")]
    Device {
        /// The URI.
        uri: String,
        /// What is wrong.
        message: String,
    },
    /// The simulated camera cannot render this pose.
    #[error("sim camera: {0}")]
    Render(#[from] render::RenderError),
    /// The scenario file is bad.
    #[error("sim camera: {0}")]
    Scenario(#[from] serra_motion::scenario::ScenarioError),
}

/// What to capture: the robot pose (commands) and the laser state. Real
/// and recorded cameras ignore the pose (they take what is there) but keep
/// it in the frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capture {
    /// Robot commands [u1, u2, u3] at capture, if known.
    pub commands: Option<[f64; 3]>,
    /// Laser pointer on.
    pub laser_on: bool,
}

/// One frame.
#[derive(Debug, Clone)]
pub struct Frame {
    /// The image.
    pub image: RgbImage,
    /// Capture time, seconds since the Unix epoch (recorded frames: the
    /// time they were served).
    pub timestamp: f64,
    /// Robot commands at capture, if known.
    pub commands: Option<[f64; 3]>,
    /// Laser state at capture.
    pub laser_on: bool,
    /// Ground truth, for rendered and recorded frames.
    pub truth: Option<GroundTruth>,
    /// Where the frame came from (a file name, `sim`, a device).
    pub source: String,
}

/// A camera.
pub trait Camera: Send {
    /// Grab one frame.
    fn grab(&mut self, capture: &Capture) -> Result<Frame, CameraError>;
    /// A one-line description (kind and source).
    fn describe(&self) -> String;
}

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// Open a camera by URI (see the module docs). `sim` uses the nominal robot
/// and camera at 1280 x 960; use [`SimCamera::new`] for anything else.
pub fn open(uri: &str) -> Result<Box<dyn Camera>, CameraError> {
    if let Some(dir) = uri.strip_prefix("fixtures:") {
        return Ok(Box::new(FixturesCamera::open(Path::new(dir))?));
    }
    if uri == "sim" {
        return Ok(Box::new(SimCamera::new(
            Scenario::builtin(),
            RobotModel::nominal(),
            CameraModel::nominal(),
        )));
    }
    if let Some(path) = uri.strip_prefix("sim:") {
        let s = Scenario::from_file(Path::new(path))?;
        return Ok(Box::new(SimCamera::new(
            s,
            RobotModel::nominal(),
            CameraModel::nominal(),
        )));
    }
    if uri.starts_with("v4l2:")
        || uri.starts_with("rtsp://")
        || uri.starts_with("http://")
        || uri.starts_with("https://")
        || uri.starts_with("file:")
    {
        return Ok(Box::new(VideoCamera::open(uri)?));
    }
    Err(CameraError::BadUri {
        uri: uri.to_string(),
        reason: "expected fixtures:DIR, sim, sim:SCENARIO.json, v4l2:N or a stream URL \
                 (rtsp://, http://, https://, file:)"
            .into(),
    })
}

/// The mock camera: recorded images with sidecar ground truth.
#[derive(Debug, Clone)]
pub struct FixturesCamera {
    uri: String,
    files: Vec<(PathBuf, PathBuf)>,
    next: usize,
}

impl FixturesCamera {
    /// Open a directory of images (`*.jpg`, `*.jpeg`, `*.png`) each with a
    /// `.json` sidecar; images without a sidecar are skipped.
    pub fn open(dir: &Path) -> Result<Self, CameraError> {
        let uri = format!("fixtures:{}", dir.display());
        let err = |message: String| CameraError::Fixtures {
            uri: uri.clone(),
            message,
        };
        let entries = std::fs::read_dir(dir).map_err(|e| err(format!("cannot read: {e}")))?;
        let mut files = Vec::new();
        for e in entries {
            let path = e.map_err(|e| err(e.to_string()))?.path();
            let ext = path
                .extension()
                .and_then(|x| x.to_str())
                .map(|x| x.to_ascii_lowercase());
            if matches!(ext.as_deref(), Some("jpg" | "jpeg" | "png")) {
                let side = path.with_extension("json");
                if side.is_file() {
                    files.push((path, side));
                }
            }
        }
        files.sort();
        if files.is_empty() {
            return Err(err("no images with a .json sidecar".into()));
        }
        Ok(Self {
            uri,
            files,
            next: 0,
        })
    }

    /// Number of recorded frames.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// Whether there are none (never true for an opened camera).
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }

    /// Frame `index` (modulo the count).
    pub fn frame(&self, index: usize) -> Result<Frame, CameraError> {
        let (img, side) = &self.files[index % self.files.len()];
        let err = |message: String| CameraError::Fixtures {
            uri: self.uri.clone(),
            message,
        };
        let image = image::open(img)
            .map_err(|e| err(format!("{}: {e}", img.display())))?
            .to_rgb8();
        let truth = GroundTruth::from_file(side).map_err(|e| err(e.to_string()))?;
        if (truth.width, truth.height) != (image.width(), image.height()) {
            return Err(err(format!(
                "{}: ground truth says {}x{}, the image is {}x{}",
                side.display(),
                truth.width,
                truth.height,
                image.width(),
                image.height()
            )));
        }
        Ok(Frame {
            image,
            timestamp: now(),
            commands: Some(truth.pose.commands),
            laser_on: truth.laser_on,
            source: img.display().to_string(),
            truth: Some(truth),
        })
    }
}

impl Camera for FixturesCamera {
    fn grab(&mut self, _capture: &Capture) -> Result<Frame, CameraError> {
        let f = self.frame(self.next)?;
        self.next = (self.next + 1) % self.files.len();
        Ok(f)
    }

    fn describe(&self) -> String {
        format!("{} ({} recorded frames)", self.uri, self.files.len())
    }
}

/// The simulated camera: renders the scenario from the pose of link 2.
#[derive(Debug, Clone)]
pub struct SimCamera {
    /// The scenario.
    pub scenario: Scenario,
    /// The robot (FK of the commands).
    pub robot: RobotModel,
    /// The camera model.
    pub camera: CameraModel,
    /// Imaging conditions.
    pub conditions: Conditions,
    /// Pallets on the bench: (index, belt y of the centre).
    pub pallets: Vec<(usize, f64)>,
    /// JPEG quality of the stream (`None`: raw frames).
    pub stream_quality: Option<u8>,
    frames: u64,
}

impl SimCamera {
    /// A simulated camera over the scenario's first pallet in place,
    /// nominal conditions, raw frames.
    pub fn new(scenario: Scenario, robot: RobotModel, camera: CameraModel) -> Self {
        let y = scenario.conveyor.work_y;
        Self {
            scenario,
            robot,
            camera,
            conditions: render::nominal_conditions(),
            pallets: vec![(0, y)],
            stream_quality: None,
            frames: 0,
        }
    }
}

impl Camera for SimCamera {
    fn grab(&mut self, capture: &Capture) -> Result<Frame, CameraError> {
        let commands = capture.commands.ok_or_else(|| CameraError::Device {
            uri: "sim".into(),
            message: "the simulated camera needs the robot commands of the pose".into(),
        })?;
        let req = RenderRequest {
            scenario: &self.scenario,
            pallets: self.pallets.clone(),
            robot: &self.robot,
            camera: &self.camera,
            commands,
            laser_on: capture.laser_on,
            conditions: &self.conditions,
            noise_seed: render::noise::sub_seed(0x51A, self.frames),
        };
        let out = render::render(&req)?;
        self.frames += 1;
        let image = match self.stream_quality {
            Some(q) => {
                render::post::jpeg_round_trip(&out.image, q).map_err(|e| CameraError::Device {
                    uri: "sim".into(),
                    message: format!("jpeg: {e}"),
                })?
            }
            None => out.image,
        };
        let mut truth = out.truth;
        truth.index = self.frames - 1;
        truth.image = format!("sim_{:06}", self.frames - 1);
        Ok(Frame {
            image,
            timestamp: now(),
            commands: Some(commands),
            laser_on: capture.laser_on,
            truth: Some(truth),
            source: "sim".into(),
        })
    }

    fn describe(&self) -> String {
        let i = self.camera.intrinsics;
        format!(
            "sim ({} pallets, {}x{}, frame {})",
            self.scenario.pallets.len(),
            i.width,
            i.height,
            self.frames
        )
    }
}

/// A real camera through OpenCV's `VideoCapture`.
pub struct VideoCamera {
    uri: String,
    cap: opencv::videoio::VideoCapture,
}

impl std::fmt::Debug for VideoCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoCamera")
            .field("uri", &self.uri)
            .finish()
    }
}

impl VideoCamera {
    /// Open `v4l2:N` or a stream URL.
    pub fn open(uri: &str) -> Result<Self, CameraError> {
        use opencv::prelude::*;
        use opencv::videoio;
        let dev = |message: String| CameraError::Device {
            uri: uri.to_string(),
            message,
        };
        let cap = if let Some(n) = uri.strip_prefix("v4l2:") {
            let index: i32 = n.parse().map_err(|_| CameraError::BadUri {
                uri: uri.to_string(),
                reason: format!("{n:?} is not a device number (v4l2:0, v4l2:1, ...)"),
            })?;
            if index < 0 {
                return Err(CameraError::BadUri {
                    uri: uri.to_string(),
                    reason: "the device number must be >= 0".into(),
                });
            }
            if !Path::new(&format!("/dev/video{index}")).exists() {
                return Err(dev(format!("no such device /dev/video{index}")));
            }
            videoio::VideoCapture::new(index, videoio::CAP_V4L2)
                .map_err(|e| dev(format!("OpenCV: {e}")))?
        } else {
            let src = uri.strip_prefix("file:").unwrap_or(uri);
            videoio::VideoCapture::from_file(src, videoio::CAP_ANY)
                .map_err(|e| dev(format!("OpenCV: {e}")))?
        };
        let opened = cap.is_opened().map_err(|e| dev(format!("OpenCV: {e}")))?;
        if !opened {
            return Err(dev(
                "cannot open the device or stream (absent, busy or unreachable)".into(),
            ));
        }
        Ok(Self {
            uri: uri.to_string(),
            cap,
        })
    }
}

impl Camera for VideoCamera {
    fn grab(&mut self, capture: &Capture) -> Result<Frame, CameraError> {
        use opencv::prelude::*;
        let dev = |message: String| CameraError::Device {
            uri: self.uri.clone(),
            message,
        };
        let mut bgr = opencv::core::Mat::default();
        let ok = self
            .cap
            .read(&mut bgr)
            .map_err(|e| dev(format!("OpenCV read: {e}")))?;
        if !ok || bgr.empty() {
            return Err(dev("no frame (stream ended or device lost)".into()));
        }
        let mut rgb = opencv::core::Mat::default();
        opencv::imgproc::cvt_color(&bgr, &mut rgb, opencv::imgproc::COLOR_BGR2RGB, 0)
            .map_err(|e| dev(format!("OpenCV colour conversion: {e}")))?;
        let (w, h) = (rgb.cols() as u32, rgb.rows() as u32);
        let rgb = if rgb.is_continuous() {
            rgb
        } else {
            rgb.try_clone().map_err(|e| dev(e.to_string()))?
        };
        let bytes = rgb.data_bytes().map_err(|e| dev(e.to_string()))?.to_vec();
        let image = RgbImage::from_raw(w, h, bytes)
            .ok_or_else(|| dev(format!("frame of {w}x{h} has the wrong size")))?;
        Ok(Frame {
            image,
            timestamp: now(),
            commands: capture.commands,
            laser_on: capture.laser_on,
            truth: None,
            source: self.uri.clone(),
        })
    }

    fn describe(&self) -> String {
        format!("{} (OpenCV VideoCapture)", self.uri)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::pallets::{fixture_frames, SetSpec};

    #[test]
    fn uris_choose_the_camera_and_bad_ones_are_named() {
        let e = open("usb:3").err().unwrap().to_string();
        assert!(e.contains("usb:3") && e.contains("fixtures:DIR"), "{e}");
        let e = open("v4l2:x").err().unwrap().to_string();
        assert!(e.contains("device number"), "{e}");
        let e = open("v4l2:97").err().unwrap().to_string();
        assert!(e.contains("/dev/video97"), "{e}");
        let e = open("fixtures:/nonexistent/dir").err().unwrap().to_string();
        assert!(e.contains("/nonexistent/dir"), "{e}");
        let e = open("sim:/nonexistent.json").err().unwrap().to_string();
        assert!(e.contains("nonexistent.json"), "{e}");
        assert!(open("sim").unwrap().describe().starts_with("sim"));
        let e = open("file:/nonexistent/video.mp4")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("cannot open"), "{e}");
    }

    #[test]
    fn fixtures_camera_cycles_and_serves_the_sidecar() {
        let dir = tempfile::tempdir().unwrap();
        let spec = SetSpec {
            seed: 9,
            width: 200,
            height: 150,
            camera: CameraModel::nominal(),
            robot: RobotModel::nominal(),
            scenario: None,
            png: false,
            style: Default::default(),
        };
        for i in 0..2 {
            for f in fixture_frames(&spec, i).unwrap() {
                std::fs::write(dir.path().join(&f.file), &f.bytes).unwrap();
                f.truth
                    .write(&dir.path().join(format!("{}.json", f.stem)))
                    .unwrap();
            }
        }
        std::fs::write(dir.path().join("stray.jpg"), b"no sidecar").unwrap();
        let mut cam = FixturesCamera::open(dir.path()).unwrap();
        assert_eq!(cam.len(), 2);
        let cap = Capture {
            commands: None,
            laser_on: false,
        };
        let a = cam.grab(&cap).unwrap();
        let b = cam.grab(&cap).unwrap();
        let c = cam.grab(&cap).unwrap();
        assert!(a.source.ends_with("img_0000.jpg") && b.source.ends_with("img_0001.jpg"));
        assert_eq!(a.image.as_raw(), c.image.as_raw());
        let t = a.truth.unwrap();
        assert_eq!(a.commands, Some(t.pose.commands));
        assert_eq!(a.image.width(), 200);
    }

    #[test]
    fn sim_camera_renders_the_pose_it_is_given() {
        let mut cam = SimCamera::new(
            Scenario::builtin(),
            RobotModel::nominal(),
            CameraModel::nominal().scaled_to(320, 240),
        );
        let u = cam.camera.survey_commands(&cam.robot, 0.0, 1000.0).unwrap();
        let f = cam
            .grab(&Capture {
                commands: Some(u),
                laser_on: true,
            })
            .unwrap();
        assert_eq!((f.image.width(), f.image.height()), (320, 240));
        let t = f.truth.unwrap();
        assert!(t.laser.is_some() && t.visible_plants().count() >= 2);
        assert!(cam
            .grab(&Capture {
                commands: None,
                laser_on: false
            })
            .is_err());
        let bad = cam.grab(&Capture {
            commands: Some([0.0, 500.0, 0.0]),
            laser_on: false,
        });
        assert!(bad.unwrap_err().to_string().contains("u2"));
    }
}
