//! Decoding ahead on a second thread, through a bounded channel. The thread sends every
//! frame, then exactly one last message: `Ok(None)` (the end) or the error. A channel that
//! closes before that message means the thread died (a panic inside the decoder): reported as
//! an error, never as the end of the input.

use std::sync::mpsc::{sync_channel, Receiver};
use std::thread::JoinHandle;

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
    /// Start calling `next` (the reader's `next_frame`) on a thread, at most `depth` frames
    /// ahead of the caller.
    pub(super) fn start(mut next: impl FnMut() -> Message + Send + 'static, depth: usize) -> Self {
        let (tx, rx) = sync_channel(depth.max(1));
        let thread = std::thread::Builder::new()
            .name("stereo-source".into())
            .spawn(move || loop {
                let message = next();
                let last = !matches!(message, Ok(Some(_)));
                // A closed channel: the source was dropped, nobody wants more frames.
                if tx.send(message).is_err() || last {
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

impl Drop for Ahead {
    /// A source dropped before its end (an error, an early stop) waits for the thread: it
    /// may be inside the decoder, and a process that exits while another thread is inside
    /// OpenCV can crash in OpenCV's teardown. Closing the channel first makes the thread's
    /// next send fail, so this waits for one frame's decode at most.
    fn drop(&mut self) {
        let (_, closed) = sync_channel(0);
        drop(std::mem::replace(&mut self.rx, closed));
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::Mat;

    fn frame(index: usize) -> StereoFrame {
        StereoFrame {
            index,
            name: format!("f{index}"),
            timestamp_ns: None,
            left: Mat::default(),
            right: Mat::default(),
            files: None,
        }
    }

    /// An `Ahead` whose decoder answers its `n`-th call (from 1) with `answer(n)`.
    fn ahead(answer: impl Fn(usize) -> Message + Send + 'static, depth: usize) -> Ahead {
        let mut n = 0;
        Ahead::start(
            move || {
                n += 1;
                answer(n)
            },
            depth,
        )
    }

    #[test]
    fn frames_then_the_end() {
        let mut a = ahead(|n| Ok((n <= 3).then(|| frame(n))), 2);
        let got: Vec<usize> = std::iter::from_fn(|| a.next_frame().unwrap())
            .map(|f| f.index)
            .collect();
        assert_eq!(got, vec![1, 2, 3]);
        assert!(a.next_frame().unwrap().is_none());
    }

    #[test]
    fn a_decoder_that_dies_is_an_error_not_an_end() {
        let mut a = ahead(
            |n| match n {
                3 => panic!("decoder crashed on purpose"),
                _ => Ok(Some(frame(n))),
            },
            1,
        );
        assert_eq!(a.next_frame().unwrap().unwrap().index, 1);
        assert_eq!(a.next_frame().unwrap().unwrap().index, 2);
        let e = a.next_frame().unwrap_err().to_string();
        assert!(
            e.contains("died after 2 frames") && e.contains("decoder crashed on purpose"),
            "{e}"
        );
        assert!(a.next_frame().unwrap().is_none());
    }

    /// Set when dropped: the decoding closure (and with it the thread) has ended.
    struct Ended(std::sync::Arc<std::sync::atomic::AtomicBool>);

    impl Drop for Ended {
        fn drop(&mut self) {
            self.0.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    }

    #[test]
    fn a_source_dropped_early_waits_for_its_decoding_thread() {
        let ended = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let guard = Ended(ended.clone());
        let mut n = 0;
        let mut a = Ahead::start(
            move || {
                let _keep = &guard;
                n += 1;
                // A slow decode: the thread is inside it when the source is dropped.
                std::thread::sleep(std::time::Duration::from_millis(50));
                Ok(Some(frame(n)))
            },
            1,
        );
        assert_eq!(a.next_frame().unwrap().unwrap().index, 1);
        drop(a);
        assert!(
            ended.load(std::sync::atomic::Ordering::SeqCst),
            "the decoding thread outlived its source"
        );
    }

    #[test]
    fn an_error_is_the_last_message() {
        let mut a = ahead(
            |n| match n {
                1 => Ok(Some(frame(1))),
                _ => Err(CvError::Invalid("frame 2 is unreadable".into())),
            },
            4,
        );
        assert!(a.next_frame().unwrap().is_some());
        assert!(a.next_frame().unwrap_err().to_string().contains("frame 2"));
        assert!(a.next_frame().unwrap().is_none());
    }
}
