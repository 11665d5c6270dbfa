//! Where the drones are, frame by frame: evaluated from the plan's polynomials at any time, or
//! read from a flight's `states.csv` as a stream (time-major rows, so memory stays one frame
//! whatever the show's length).

use std::fs::File;
use std::path::{Path, PathBuf};

use aeroswarm_types::Vec3;

use crate::VizError;
use crate::folder::ShowFolder;

/// Which positions to draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The plan: exact positions from the polynomials.
    Plan,
    /// The flight in `states.csv`.
    Flown,
}

impl Source {
    /// The flight when the folder has one, else the plan.
    pub fn default_for(folder: &ShowFolder) -> Source {
        if folder.states.is_some() {
            Source::Flown
        } else {
            Source::Plan
        }
    }
}

/// One frame: the time and every drone's position.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Time (s).
    pub t: f64,
    /// Position of each drone (m, ENU).
    pub positions: Vec<Vec3>,
}

/// Reads `states.csv` (`drone,t,x,y,z,…`, rows grouped by time, drones in order within a time)
/// one frame at a time.
pub struct StatesReader {
    path: PathBuf,
    reader: csv::Reader<File>,
    drones: usize,
    record: csv::StringRecord,
    pending: bool,
}

fn field(path: &Path, rec: &csv::StringRecord, i: usize, name: &str) -> Result<f64, VizError> {
    let line = rec.position().map_or(0, |p| p.line());
    let s = rec.get(i).ok_or_else(|| VizError::Csv {
        path: path.to_path_buf(),
        line,
        message: format!("missing column `{name}`"),
    })?;
    let v: f64 = s.trim().parse().map_err(|_| VizError::Csv {
        path: path.to_path_buf(),
        line,
        message: format!("`{name}` is not a number: `{s}`"),
    })?;
    if !v.is_finite() {
        return Err(VizError::Csv {
            path: path.to_path_buf(),
            line,
            message: format!("`{name}` is not finite: `{s}`"),
        });
    }
    Ok(v)
}

impl StatesReader {
    /// Opens `path` for a fleet of `drones`.
    pub fn open(path: &Path, drones: usize) -> Result<StatesReader, VizError> {
        let file = File::open(path).map_err(|e| VizError::read(path, e))?;
        let mut reader = csv::ReaderBuilder::new().from_reader(file);
        let headers = reader.headers().map_err(|e| VizError::Csv {
            path: path.to_path_buf(),
            line: 1,
            message: e.to_string(),
        })?;
        let want = ["drone", "t", "x", "y", "z"];
        if headers.len() < want.len() || want.iter().zip(headers.iter()).any(|(a, b)| *a != b) {
            return Err(VizError::Csv {
                path: path.to_path_buf(),
                line: 1,
                message: format!(
                    "the header must start with `drone,t,x,y,z`, found `{}`",
                    headers.iter().collect::<Vec<_>>().join(",")
                ),
            });
        }
        Ok(StatesReader {
            path: path.to_path_buf(),
            reader,
            drones,
            record: csv::StringRecord::new(),
            pending: false,
        })
    }

    fn read_record(&mut self) -> Result<bool, VizError> {
        self.reader
            .read_record(&mut self.record)
            .map_err(|e| VizError::Csv {
                path: self.path.clone(),
                line: e.position().map_or(0, |p| p.line()),
                message: e.to_string(),
            })
    }

    /// The next frame, or `None` at the end of the file.
    pub fn next_frame(&mut self) -> Result<Option<Frame>, VizError> {
        let mut positions = Vec::with_capacity(self.drones);
        let mut t = f64::NAN;
        let mut first_line = 0;
        loop {
            if !self.pending && !self.read_record()? {
                break;
            }
            self.pending = false;
            let rec = &self.record;
            let line = rec.position().map_or(0, |p| p.line());
            let d = field(&self.path, rec, 0, "drone")?;
            let rt = field(&self.path, rec, 1, "t")?;
            if positions.is_empty() {
                t = rt;
                first_line = line;
            } else if (rt - t).abs() > 1e-9 {
                // The first row of the next frame: keep it for the next call.
                self.pending = true;
                break;
            }
            if d != positions.len() as f64 {
                return Err(VizError::Csv {
                    path: self.path.clone(),
                    line,
                    message: format!(
                        "expected drone {} at t = {t}, found {d} (rows must be grouped by time, drones in order)",
                        positions.len()
                    ),
                });
            }
            positions.push(Vec3::new(
                field(&self.path, rec, 2, "x")?,
                field(&self.path, rec, 3, "y")?,
                field(&self.path, rec, 4, "z")?,
            ));
        }
        if positions.is_empty() {
            return Ok(None);
        }
        if positions.len() != self.drones {
            return Err(VizError::Csv {
                path: self.path.clone(),
                line: first_line,
                message: format!(
                    "the frame at t = {t} (from this line) has {} drones, the plan {}",
                    positions.len(),
                    self.drones
                ),
            });
        }
        Ok(Some(Frame { t, positions }))
    }
}

/// Frames at chosen times, from either source. For the flight, each wanted time gets the
/// recorded frame nearest to it, so frames are never invented; past the end of the recording
/// (by more than one recording step) the stream ends.
pub struct FrameStream<'a> {
    folder: &'a ShowFolder,
    times: Vec<f64>,
    next: usize,
    states: Option<StatesReader>,
    prev: Option<Frame>,
    cur: Option<Frame>,
}

impl<'a> FrameStream<'a> {
    /// Frames of `folder` at `times` (ascending) from `source`.
    pub fn new(
        folder: &'a ShowFolder,
        source: Source,
        times: Vec<f64>,
    ) -> Result<FrameStream<'a>, VizError> {
        let states = match source {
            Source::Plan => None,
            Source::Flown => {
                let path = folder.states.as_ref().ok_or_else(|| VizError::Missing {
                    dir: folder.dir.clone(),
                    file: "states.csv",
                    hint: "fly the show with `aeroswarm sim`, or draw the plan (--source plan)",
                })?;
                Some(StatesReader::open(path, folder.drones())?)
            }
        };
        Ok(FrameStream {
            folder,
            times,
            next: 0,
            states,
            prev: None,
            cur: None,
        })
    }

    /// The next frame, or `None` when the wanted times or the recording run out.
    pub fn next_frame(&mut self) -> Result<Option<Frame>, VizError> {
        let Some(&want) = self.times.get(self.next) else {
            return Ok(None);
        };
        self.next += 1;
        let Some(reader) = self.states.as_mut() else {
            return Ok(Some(Frame {
                t: want,
                positions: self.folder.planned(want),
            }));
        };
        while self.cur.as_ref().is_none_or(|c| c.t < want - 1e-9) {
            match reader.next_frame()? {
                Some(f) => self.prev = self.cur.replace(f),
                None => {
                    // The recording ended before `want`: its last frame still answers when
                    // `want` is within one recording step of it.
                    let step = match (&self.prev, &self.cur) {
                        (Some(p), Some(c)) => c.t - p.t,
                        _ => 0.0,
                    };
                    return Ok(self
                        .cur
                        .as_ref()
                        .filter(|c| want - c.t <= step + 1e-9)
                        .cloned());
                }
            }
        }
        let cur = self.cur.as_ref().map(|c| (c.t - want, c));
        let prev = self.prev.as_ref().map(|p| (want - p.t, p));
        Ok(match (prev, cur) {
            (Some((dp, p)), Some((dc, _))) if dp < dc => Some(p.clone()),
            (_, c) => c.map(|(_, c)| c.clone()),
        })
    }
}

/// `count` evenly spaced times over `[from, to]` (both included when `count` ≥ 2).
pub fn even_times(from: f64, to: f64, count: usize) -> Vec<f64> {
    match count {
        0 => Vec::new(),
        1 => vec![from],
        n => (0..n)
            .map(|k| from + (to - from) * k as f64 / (n - 1) as f64)
            .collect(),
    }
}
