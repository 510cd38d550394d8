//! Corner detection with a time budget per attempt.
//!
//! OpenCV's detectors cannot be interrupted, and `findChessboardCorners` can search a board
//! that runs out of the view for many minutes (one 1280x960 view of a 10x7 board: more than
//! six). So each attempt runs in a helper process, the `stereo-calib` program itself started
//! as `stereo-calib detect-worker`, which is killed when the attempt runs out of its budget:
//! the calibration never waits longer than the budget, and no abandoned search keeps a core
//! busy. Workers are reused (at most one per detection thread); a killed or crashed one is
//! replaced by a fresh one at the next attempt. A detector that crashes (a signal in OpenCV)
//! costs that attempt, not the run.
//!
//! The protocol on the worker's stdin and stdout, integers little-endian: a request is
//! `method u8` (0 classic, 1 SB, 2 symmetric circles, 3 asymmetric circles), `cols u32,
//! rows u32, width u32, height u32`, then `width * height` grey bytes, row by row; the reply is `status u8` (0: not found, 1: found, 2: OpenCV error),
//! then for 1 `n u32` and `n` corners as two `f32`, for 2 `len u32` and `len` bytes of text.

use std::io::{self, BufReader, BufWriter, Read, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::Mutex;
use std::time::Duration;

use opencv::core::{Mat, Point2f, Vector};
use opencv::prelude::*;
use stereo_cv::CvContext;

use super::detect::{self, Method};
use super::error::CalibError;

/// The hidden subcommand that runs a worker.
pub const WORKER_COMMAND: &str = "detect-worker";

/// Largest image side a request may announce, px: bounds the worker's allocation.
const MAX_SIDE_PX: u32 = 1 << 15;

/// How long one detection attempt on one image may take, and the program that runs it.
#[derive(Debug, Clone, PartialEq)]
pub struct Budget {
    /// Time allowed per attempt (one detector on one prepared image).
    pub per_attempt: Duration,
    /// The program started as `PROGRAM detect-worker`: the `stereo-calib` binary.
    pub program: PathBuf,
}

impl Budget {
    /// A budget run by the current executable, which must be `stereo-calib` (or another
    /// program that calls [`serve`] for the `detect-worker` argument).
    pub fn current_exe(per_attempt: Duration) -> Result<Self, CalibError> {
        let program = std::env::current_exe().map_err(|e| {
            CalibError::setting(
                "--detect-budget-s",
                format!("cannot find the stereo-calib program to run detection workers: {e}"),
            )
        })?;
        Ok(Budget { per_attempt, program })
    }
}

/// What one budgeted attempt gave.
#[derive(Debug)]
pub enum Outcome {
    /// The whole board, in the attempt image's pixels.
    Found(Vector<Point2f>),
    /// The detector finished without the whole board.
    NotFound,
    /// The detector was stopped at the end of its budget.
    OutOfBudget,
    /// The detector failed (an OpenCV error, or its process died), with the reason.
    Failed(String),
}

#[derive(Debug)]
struct Worker {
    child: Child,
    stdin: BufWriter<ChildStdin>,
    replies: Receiver<io::Result<Reply>>,
}

#[derive(Debug)]
enum Reply {
    NotFound,
    Found(Vec<(f32, f32)>),
    Error(String),
}

impl Worker {
    fn start(program: &PathBuf) -> Result<Self, CalibError> {
        let mut child = Command::new(program)
            .arg(WORKER_COMMAND)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| {
                CalibError::setting(
                    "--detect-budget-s",
                    format!(
                        "cannot start the detection worker {} {WORKER_COMMAND}: {e}",
                        program.display()
                    ),
                )
            })?;
        let (stdin, stdout) = match (child.stdin.take(), child.stdout.take()) {
            (Some(i), Some(o)) => (i, o),
            _ => {
                return Err(CalibError::setting(
                    "--detect-budget-s",
                    "the detection worker has no pipes",
                ))
            }
        };
        let (tx, replies) = mpsc::channel();
        std::thread::spawn(move || {
            let mut out = BufReader::new(stdout);
            loop {
                let reply = read_reply(&mut out);
                let failed = reply.is_err();
                if tx.send(reply).is_err() || failed {
                    return;
                }
            }
        });
        Ok(Worker {
            child,
            stdin: BufWriter::new(stdin),
            replies,
        })
    }

    /// Send one request and wait for its reply at most `budget`.
    fn ask(&mut self, request: &[u8], image: &[u8], budget: Duration) -> Result<Reply, Stop> {
        let sent = self
            .stdin
            .write_all(request)
            .and_then(|_| self.stdin.write_all(image))
            .and_then(|_| self.stdin.flush());
        if let Err(e) = sent {
            return Err(Stop::Died(e.to_string()));
        }
        match self.replies.recv_timeout(budget) {
            Ok(Ok(reply)) => Ok(reply),
            Ok(Err(e)) => Err(Stop::Died(e.to_string())),
            Err(RecvTimeoutError::Timeout) => Err(Stop::Timeout),
            Err(RecvTimeoutError::Disconnected) => Err(Stop::Died("no reply".into())),
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

enum Stop {
    Timeout,
    Died(String),
}

/// Worker processes shared by the detection threads.
#[derive(Debug)]
pub struct Pool {
    budget: Budget,
    idle: Mutex<Vec<Worker>>,
}

impl Pool {
    pub fn new(budget: Budget) -> Self {
        Pool {
            budget,
            idle: Mutex::new(Vec::new()),
        }
    }

    /// The time allowed per attempt.
    pub fn per_attempt(&self) -> Duration {
        self.budget.per_attempt
    }

    /// Run `method` on the grey `image` in a worker, within the budget.
    pub(super) fn find(
        &self,
        image: &Mat,
        cols: u32,
        rows: u32,
        method: Method,
    ) -> Result<Outcome, CalibError> {
        // The pixels as one block: a view into a larger image is copied first.
        let copy;
        let image = if image.is_continuous() {
            image
        } else {
            copy = image
                .try_clone()
                .cv_context(|| "copying the image for the detection worker".into())?;
            &copy
        };
        let bytes = image
            .data_bytes()
            .cv_context(|| "reading the image for the detection worker".into())?;
        let mut request = Vec::with_capacity(17);
        request.push(method_code(method));
        for v in [cols, rows, image.cols() as u32, image.rows() as u32] {
            request.extend_from_slice(&v.to_le_bytes());
        }
        let worker = self.idle.lock().ok().and_then(|mut idle| idle.pop());
        let mut worker = match worker {
            Some(w) => w,
            None => Worker::start(&self.budget.program)?,
        };
        match worker.ask(&request, bytes, self.budget.per_attempt) {
            Ok(reply) => {
                if let Ok(mut idle) = self.idle.lock() {
                    idle.push(worker);
                }
                Ok(match reply {
                    Reply::NotFound => Outcome::NotFound,
                    Reply::Found(points) => {
                        Outcome::Found(points.into_iter().map(|(x, y)| Point2f::new(x, y)).collect())
                    }
                    Reply::Error(text) => Outcome::Failed(text),
                })
            }
            // Dropping the worker kills it.
            Err(Stop::Timeout) => Ok(Outcome::OutOfBudget),
            Err(Stop::Died(why)) => Ok(Outcome::Failed(format!("the detector's process ended ({why})"))),
        }
    }
}

fn method_code(method: Method) -> u8 {
    match method {
        Method::Classic => 0,
        Method::Sb => 1,
        Method::Circles => 2,
        Method::Acircles => 3,
    }
}

fn read_u32(r: &mut impl Read) -> io::Result<u32> {
    let mut b = [0u8; 4];
    r.read_exact(&mut b)?;
    Ok(u32::from_le_bytes(b))
}

fn read_reply(r: &mut impl Read) -> io::Result<Reply> {
    let mut status = [0u8; 1];
    r.read_exact(&mut status)?;
    match status[0] {
        0 => Ok(Reply::NotFound),
        1 => {
            let n = read_u32(r)? as usize;
            let mut bytes = vec![0u8; n.min(1 << 20) * 8];
            r.read_exact(&mut bytes)?;
            let f = |c: &[u8]| f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            Ok(Reply::Found(
                bytes.chunks_exact(8).map(|c| (f(&c[..4]), f(&c[4..]))).collect(),
            ))
        }
        2 => {
            let n = read_u32(r)? as usize;
            let mut bytes = vec![0u8; n.min(1 << 16)];
            r.read_exact(&mut bytes)?;
            Ok(Reply::Error(String::from_utf8_lossy(&bytes).into_owned()))
        }
        s => Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("unknown reply status {s}"),
        )),
    }
}

/// The worker's side: answer requests from stdin on stdout until stdin closes.
pub fn serve() -> io::Result<()> {
    // The parent runs one worker per detection thread: one OpenCV thread each.
    let _ = opencv::core::set_num_threads(1);
    let mut input = BufReader::new(io::stdin().lock());
    let mut output = BufWriter::new(io::stdout().lock());
    loop {
        let mut method = [0u8; 1];
        match input.read_exact(&mut method) {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(e),
        }
        let (cols, rows, width, height) = (
            read_u32(&mut input)?,
            read_u32(&mut input)?,
            read_u32(&mut input)?,
            read_u32(&mut input)?,
        );
        if width == 0 || height == 0 || width > MAX_SIDE_PX || height > MAX_SIDE_PX {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "image size out of range",
            ));
        }
        let mut pixels = vec![0u8; width as usize * height as usize];
        input.read_exact(&mut pixels)?;
        let method = match method[0] {
            0 => Method::Classic,
            1 => Method::Sb,
            2 => Method::Circles,
            3 => Method::Acircles,
            m => {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidData,
                    format!("unknown method {m}"),
                ))
            }
        };
        let found = Mat::new_rows_cols_with_data(height as i32, width as i32, &pixels)
            .and_then(|image| image.try_clone())
            .and_then(|image| detect::find_board(&image, cols, rows, method))
            .map_err(|e| e.to_string());
        match found {
            Ok(None) => output.write_all(&[0])?,
            Ok(Some(corners)) => {
                output.write_all(&[1])?;
                output.write_all(&(corners.len() as u32).to_le_bytes())?;
                for p in corners.iter() {
                    output.write_all(&p.x.to_le_bytes())?;
                    output.write_all(&p.y.to_le_bytes())?;
                }
            }
            Err(text) => {
                output.write_all(&[2])?;
                output.write_all(&(text.len() as u32).to_le_bytes())?;
                output.write_all(text.as_bytes())?;
            }
        }
        output.flush()?;
    }
}
