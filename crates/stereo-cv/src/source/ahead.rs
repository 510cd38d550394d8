//! Decoding ahead on a second thread, through a bounded channel. The thread sends every
//! frame, then exactly one last message: `Ok(None)` (the end) or the error. A channel that
//! closes before that message means the thread died (a panic inside the decoder): reported as
//! an error, never as the end of the input.

use std::sync::mpsc::{sync_channel, Receiver};
use std::thread::JoinHandle;

use super::reader::Reader;
use super::StereoFrame;
use crate::CvError;

type Message = Result<Option<StereoFrame>, CvError>;

#[derive(Debug)]
pub(super) struct Ahead {
    rx: Receiver<Message>,
    thread: Option<JoinHandle<()>>,
    received: usize,
    done: bool,
}

impl Ahead {
    /// Start decoding `reader` on a thread, at most `depth` frames ahead of the caller.
    pub(super) fn start(mut reader: Reader, depth: usize) -> Self {
        let (tx, rx) = sync_channel(depth.max(1));
        let thread = std::thread::Builder::new()
            .name("stereo-source".into())
            .spawn(move || loop {
                let next = reader.next_frame();
                let last = !matches!(next, Ok(Some(_)));
                // A closed channel: the source was dropped, nobody wants more frames.
                if tx.send(next).is_err() || last {
                    break;
                }
            });
        match thread {
            Ok(handle) => Self {
                rx,
                thread: Some(handle),
                received: 0,
                done: false,
            },
            Err(e) => {
                // No thread: report it as the first (and last) message.
                let (tx, rx) = sync_channel(1);
                let _ = tx.send(Err(CvError::Invalid(format!(
                    "cannot start the frame decoding thread: {e}"
                ))));
                Self {
                    rx,
                    thread: None,
                    received: 0,
                    done: false,
                }
            }
        }
    }

    pub(super) fn next_frame(&mut self) -> Message {
        if self.done {
            return Ok(None);
        }
        match self.rx.recv() {
            Ok(Ok(Some(frame))) => {
                self.received += 1;
                Ok(Some(frame))
            }
            Ok(last) => {
                self.done = true;
                last
            }
            Err(_) => {
                self.done = true;
                let why = match self.thread.take().map(JoinHandle::join) {
                    Some(Err(panic)) => panic
                        .downcast_ref::<String>()
                        .cloned()
                        .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                        .unwrap_or_else(|| "a panic".into()),
                    _ => "no reason given".into(),
                };
                Err(CvError::Invalid(format!(
                    "the frame decoding thread died after {} frames ({why}): the input was not read to its end",
                    self.received
                )))
            }
        }
    }
}
