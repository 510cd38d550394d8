//! Stereo frames from a ROS bag: a ROS 1 `.bag` (format 2.0, through the `rosbag` crate) or
//! an MCAP file as ROS 2 records it (through Foxglove's `mcap` crate), a left and a right
//! image topic each of `sensor_msgs/Image` or `sensor_msgs/CompressedImage`.
//!
//! # Reading
//! Two passes over the file, each in file order and never holding more than the messages of
//! frames still incomplete: the first reads only the header stamps of the two topics and pairs
//! them (it copies no more than a message's first 4 KiB, not its pixels); the second decodes
//! the pairs kept (`every`, `max_frames`) as the frames are asked for.
//!
//! # Pairing (one rule for both formats)
//! Each message's time is its header stamp (`header.stamp`); when every stamp of both topics
//! is zero (a driver that does not stamp), the time the message was recorded instead. A left
//! and a right message pair when each is the other's nearest in time and they are less than
//! half a frame period apart, the period being the median step between left stamps: an exact
//! match always pairs, two cameras triggered apart by a few milliseconds pair too, a dropped
//! frame leaves its partner unpaired. Frames come in the order of their left stamps; a frame's
//! name is that stamp in ns and its timestamp that stamp.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use opencv::core::Mat;

use super::rosmsg::{self, Kind, Serialization};
use super::Color;
use crate::files::Unpaired;
use crate::CvError;

const ROS1_MAGIC: &[u8] = b"#ROSBAG V2.0\n";
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";
const SIDES: [&str; 2] = ["left", "right"];

/// One message of the two topics, as read from the file.
#[derive(Debug)]
struct Msg {
    side: usize,
    log_time: u64,
    data: Vec<u8>,
}

/// How much of each message a pass keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Keep {
    /// The first [`HEADER_BYTES`]: the first pass reads only the header stamp, and an image
    /// message is mostly pixels.
    Header,
    /// The whole message: the second pass decodes the image.
    Whole,
}

/// Bytes of a message the first pass keeps. A header (seq, stamp, frame_id) fits in far less
/// unless its frame_id is thousands of characters long; then the stamp cannot be read, and
/// the error says why.
const HEADER_BYTES: usize = 4096;

impl Keep {
    fn take(self, data: std::borrow::Cow<'_, [u8]>) -> Vec<u8> {
        match self {
            Keep::Header => data[..data.len().min(HEADER_BYTES)].to_vec(),
            Keep::Whole => data.into_owned(),
        }
    }
}

/// A frame ready for the reader.
#[derive(Debug)]
pub(super) struct BagFrame {
    pub name: String,
    pub stamp_ns: u64,
    pub left: Mat,
    pub right: Mat,
}

/// A ROS 1 bag opened and checked: its connections and chunks from the index section.
struct Ros1 {
    bag: rosbag::RosBag,
    chunks: Vec<u64>,
    /// `(connection id, topic, type)`.
    connections: Vec<(u32, String, String)>,
}

impl std::fmt::Debug for Ros1 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ros1")
            .field("chunks", &self.chunks.len())
            .field("connections", &self.connections)
            .finish_non_exhaustive()
    }
}

/// The messages of the two topics in file order: one pass over the file.
enum Messages {
    Ros1 {
        bag: Arc<Ros1>,
        /// Connection id -> side.
        sides: HashMap<u32, usize>,
        next_chunk: usize,
        buffered: VecDeque<Msg>,
        keep: Keep,
    },
    Mcap {
        reader: Box<mcap::io::MessageReader<BufReader<File>>>,
        keep: Keep,
        topics: [String; 2],
        /// Every topic seen, with its schema name and message encoding (for errors).
        seen: BTreeMap<String, (String, String)>,
    },
}

impl std::fmt::Debug for Messages {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Messages::Ros1 { next_chunk, .. } => write!(f, "Messages::Ros1 {{ next_chunk: {next_chunk} }}"),
            Messages::Mcap { topics, .. } => write!(f, "Messages::Mcap {{ topics: {topics:?} }}"),
        }
    }
}

impl Messages {
    /// The next message of the two topics, `None` at the end of the file.
    fn next(&mut self) -> Result<Option<Msg>, String> {
        match self {
            Messages::Ros1 {
                bag,
                sides,
                next_chunk,
                buffered,
                keep,
            } => loop {
                if let Some(m) = buffered.pop_front() {
                    return Ok(Some(m));
                }
                let Some(&pos) = bag.chunks.get(*next_chunk) else {
                    return Ok(None);
                };
                *next_chunk += 1;
                read_chunk(&bag.bag, pos, sides, *keep, buffered)
                    .map_err(|e| format!("the chunk at byte {pos}: {e}"))?;
            },
            Messages::Mcap {
                reader,
                topics,
                seen,
                keep,
            } => {
                for m in reader.by_ref() {
                    let m = m.map_err(|e| format!("damaged MCAP data: {e}"))?;
                    let topic = &m.channel.topic;
                    if !seen.contains_key(topic) {
                        let schema = m
                            .channel
                            .schema
                            .as_ref()
                            .map_or_else(|| "no schema".to_owned(), |s| s.name.clone());
                        seen.insert(topic.clone(), (schema, m.channel.message_encoding.clone()));
                    }
                    if let Some(side) = topics.iter().position(|t| t == topic) {
                        return Ok(Some(Msg {
                            side,
                            log_time: m.log_time,
                            data: keep.take(m.data),
                        }));
                    }
                }
                Ok(None)
            }
        }
    }
}

/// The messages of our connections in the chunk at `pos`, into `out`.
fn read_chunk(
    bag: &rosbag::RosBag,
    pos: u64,
    sides: &HashMap<u32, usize>,
    keep: Keep,
    out: &mut VecDeque<Msg>,
) -> Result<(), String> {
    let mut records = bag.chunk_records();
    records.seek(pos).map_err(|e| e.to_string())?;
    let chunk = match records.next() {
        Some(Ok(rosbag::ChunkRecord::Chunk(c))) => c,
        Some(Ok(_)) => return Err("the index points at a record that is not a chunk".into()),
        Some(Err(e)) => return Err(e.to_string()),
        None => return Err("the index points past the chunk section".into()),
    };
    for record in chunk.messages() {
        match record.map_err(|e| e.to_string())? {
            rosbag::MessageRecord::MessageData(m) => {
                if let Some(&side) = sides.get(&m.conn_id) {
                    out.push_back(Msg {
                        side,
                        log_time: m.time,
                        data: keep.take(std::borrow::Cow::Borrowed(m.data)),
                    });
                }
            }
            rosbag::MessageRecord::Connection(_) => {}
        }
    }
    Ok(())
}

/// The file, of either format, ready for passes.
#[derive(Debug)]
enum Container {
    Ros1(Arc<Ros1>),
    Mcap(PathBuf),
}

impl Container {
    fn open(path: &Path) -> Result<Self, CvError> {
        let mut head = [0u8; 13];
        let n = File::open(path)
            .and_then(|mut f| read_up_to(&mut f, &mut head))
            .map_err(|source| CvError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        let head = &head[..n];
        if head.starts_with(MCAP_MAGIC) {
            return Ok(Container::Mcap(path.to_path_buf()));
        }
        if head == ROS1_MAGIC {
            return open_ros1(path).map(|r| Container::Ros1(Arc::new(r)));
        }
        if head.starts_with(b"#ROSBAG V") {
            return Err(CvError::file(
                path,
                format!(
                    "a ROS bag of format {} is not read, only 2.0 (`rosbag fix` converts older bags)",
                    String::from_utf8_lossy(&head[9..]).trim()
                ),
            ));
        }
        if head.starts_with(b"SQLite format 3") {
            return Err(CvError::file(
                path,
                "a ROS 2 SQLite bag (.db3) is not read: record with `--storage mcap` or convert it with `ros2 bag convert` to MCAP",
            ));
        }
        Err(CvError::file(
            path,
            "not a ROS bag: neither a ROS 1 bag (#ROSBAG V2.0) nor an MCAP file",
        ))
    }

    /// One pass over the messages of `topics`; `Err` names the topic list when one is unknown
    /// (ROS 1; an MCAP file is checked after the first pass, see [`BagStream::open`]).
    fn messages(&self, path: &Path, topics: &[String; 2], keep: Keep) -> Result<Messages, CvError> {
        match self {
            Container::Ros1(bag) => {
                let mut sides = HashMap::new();
                for (side, topic) in topics.iter().enumerate() {
                    for (id, t, _) in &bag.connections {
                        if t == topic {
                            sides.insert(*id, side);
                        }
                    }
                }
                Ok(Messages::Ros1 {
                    bag: Arc::clone(bag),
                    sides,
                    next_chunk: 0,
                    buffered: VecDeque::new(),
                    keep,
                })
            }
            Container::Mcap(p) => {
                let file = File::open(p).map_err(|source| CvError::Io {
                    path: path.to_path_buf(),
                    source,
                })?;
                // A damaged length must not allocate without bound: records (and the records
                // inside a chunk) of at most 64 times the file, between 64 MiB and 1 GiB.
                let len = file.metadata().map_or(0, |m| m.len());
                let limit = usize::try_from(len.saturating_mul(64))
                    .unwrap_or(usize::MAX)
                    .clamp(64 << 20, 1 << 30);
                let options = mcap::sans_io::LinearReaderOptions::default().with_record_length_limit(limit);
                Ok(Messages::Mcap {
                    reader: Box::new(mcap::io::MessageReader::new_with_options(
                        BufReader::new(file),
                        options,
                    )),
                    topics: topics.clone(),
                    seen: BTreeMap::new(),
                    keep,
                })
            }
        }
    }
}

fn read_up_to(f: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match f.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// Check the bag header ourselves before the `rosbag` crate slices the file by it (a bag cut
/// off while recording has an index position past its end, or 0), then read the index.
fn open_ros1(path: &Path) -> Result<Ros1, CvError> {
    let err = |m: String| CvError::file(path, m);
    let len = std::fs::metadata(path)
        .map_err(|source| CvError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    let mut head = vec![0u8; 64 * 1024];
    let n = File::open(path)
        .and_then(|mut f| read_up_to(&mut f, &mut head))
        .map_err(|source| CvError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let (index_pos, start) = ros1_header(&head[..n]).map_err(|m| err(format!("damaged bag header: {m}")))?;
    if index_pos == 0 {
        return Err(err(
            "the bag has no index (a recording that was not closed?): `rosbag reindex` it first".into(),
        ));
    }
    if index_pos < start || index_pos > len {
        return Err(err(format!(
            "truncated or damaged: the header puts the index at byte {index_pos} but the file has {len} bytes (a copy cut short, or a recording that was not closed: `rosbag reindex` repairs the latter)"
        )));
    }
    let bag = rosbag::RosBag::new(path).map_err(|e| err(format!("not a readable ROS bag: {e}")))?;
    let mut chunks = Vec::new();
    let mut connections = Vec::new();
    for record in bag.index_records() {
        match record.map_err(|e| err(format!("damaged index (after byte {index_pos}): {e}")))? {
            rosbag::IndexRecord::Connection(c) => {
                connections.push((c.id, c.topic.to_owned(), c.tp.to_owned()))
            }
            rosbag::IndexRecord::ChunkInfo(c) => chunks.push(c.chunk_pos),
            rosbag::IndexRecord::IndexData(_) => {}
        }
    }
    chunks.sort_unstable();
    Ok(Ros1 {
        bag,
        chunks,
        connections,
    })
}

/// `(index_pos, start of the chunk section)` from the first bytes of a ROS 1 bag.
fn ros1_header(b: &[u8]) -> Result<(u64, u64), String> {
    let short = || "the file ends inside it".to_owned();
    let u32_at = |at: usize| -> Result<usize, String> {
        let s = b.get(at..at + 4).ok_or_else(short)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]) as usize)
    };
    let mut at = ROS1_MAGIC.len();
    let header_len = u32_at(at)?;
    at += 4;
    let header = b.get(at..at + header_len).ok_or_else(short)?;
    let mut fields = header;
    let mut index_pos = None;
    let mut is_header = false;
    while !fields.is_empty() {
        let n = fields
            .get(..4)
            .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]) as usize)
            .ok_or_else(|| "a field is cut".to_owned())?;
        let field = fields.get(4..4 + n).ok_or_else(|| "a field is cut".to_owned())?;
        fields = &fields[4 + n..];
        let Some(eq) = field.iter().position(|&c| c == b'=') else {
            return Err("a field has no '='".into());
        };
        let (name, value) = (&field[..eq], &field[eq + 1..]);
        match name {
            b"op" => is_header = value == [0x03],
            b"index_pos" => {
                let v: [u8; 8] = value
                    .try_into()
                    .map_err(|_| "index_pos is not 8 bytes".to_owned())?;
                index_pos = Some(u64::from_le_bytes(v));
            }
            _ => {}
        }
    }
    if !is_header {
        return Err("the first record is not a bag header (op 0x03)".into());
    }
    let index_pos = index_pos.ok_or_else(|| "no index_pos field".to_owned())?;
    at += header_len;
    let data_len = u32_at(at)?;
    Ok((index_pos, (at + 4 + data_len) as u64))
}

/// One planned frame: the ordinals (position among the messages of its topic, from 0) of its
/// left and right message and its time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Planned {
    ords: [usize; 2],
    stamp_ns: u64,
}

/// The result of [`pair_times`]: the pairs in left-time order, the left and right messages
/// left over (`(ordinal, time)`), and the frame period (ns) when there are two left times.
#[derive(Debug, Default)]
struct Pairing {
    pairs: Vec<Planned>,
    unpaired: [Vec<(usize, u64)>; 2],
    period_ns: Option<u64>,
}

/// The pairing rule of the module doc over `(ordinal, time)` lists of each side.
fn pair_times(left: &[(usize, u64)], right: &[(usize, u64)]) -> Pairing {
    let sorted = |v: &[(usize, u64)]| {
        let mut v = v.to_vec();
        v.sort_by_key(|&(o, t)| (t, o));
        v
    };
    let (l, r) = (sorted(left), sorted(right));
    let mut steps: Vec<u64> = l.windows(2).map(|w| w[1].1 - w[0].1).filter(|&d| d > 0).collect();
    steps.sort_unstable();
    let period_ns = steps.get(steps.len() / 2).copied();
    // The index in `other` of the time nearest to `t` (the earlier one on a tie).
    let nearest = |other: &[(usize, u64)], t: u64| -> Option<usize> {
        let i = other.partition_point(|&(_, x)| x < t);
        let before = i.checked_sub(1);
        let after = (i < other.len()).then_some(i);
        match (before, after) {
            (Some(b), Some(a)) => Some(if t - other[b].1 <= other[a].1 - t { b } else { a }),
            (b, a) => b.or(a),
        }
    };
    let close = |a: u64, b: u64| {
        let d = a.abs_diff(b);
        d == 0 || period_ns.is_some_and(|p| 2 * u128::from(d) < u128::from(p))
    };
    let mut out = Pairing {
        period_ns,
        ..Pairing::default()
    };
    let mut right_used = vec![false; r.len()];
    for (li, &(lo, lt)) in l.iter().enumerate() {
        let paired = nearest(&r, lt)
            .filter(|&ri| !right_used[ri] && nearest(&l, r[ri].1) == Some(li) && close(lt, r[ri].1));
        match paired {
            Some(ri) => {
                right_used[ri] = true;
                out.pairs.push(Planned {
                    ords: [lo, r[ri].0],
                    stamp_ns: lt,
                });
            }
            None => out.unpaired[0].push((lo, lt)),
        }
    }
    for (ri, &m) in r.iter().enumerate() {
        if !right_used[ri] {
            out.unpaired[1].push(m);
        }
    }
    out
}

fn seconds(ns: u64) -> String {
    format!("{}.{:09} s", ns / 1_000_000_000, ns % 1_000_000_000)
}

/// The frames of a bag, decoded on demand (see the module doc).
#[derive(Debug)]
pub(super) struct BagStream {
    path: PathBuf,
    topics: [String; 2],
    kinds: [(Serialization, Kind); 2],
    plan: Vec<Planned>,
    /// Ordinal of a message -> the frame it belongs to, for the frames that will be read.
    wanted: [HashMap<usize, usize>; 2],
    /// Messages of each topic seen in the second pass.
    seen: [usize; 2],
    pending: BTreeMap<usize, [Option<Vec<u8>>; 2]>,
    messages: Messages,
    unpaired: Vec<Unpaired>,
    period_ns: Option<u64>,
}

impl BagStream {
    /// Open, check the topics, read every stamp and pair them; `keep(index)` says which frames
    /// will be asked for (the others are never decoded).
    pub(super) fn open(
        path: &Path,
        left_topic: &str,
        right_topic: &str,
        keep: impl Fn(usize) -> bool,
    ) -> Result<Self, CvError> {
        let resolved;
        let path = if path.is_dir() {
            resolved = mcap_in_folder(path)?;
            resolved.as_path()
        } else {
            path
        };
        let err = |m: String| CvError::file(path, m);
        if !path.is_file() {
            return Err(err("no such bag file".into()));
        }
        let topics = [left_topic.to_owned(), right_topic.to_owned()];
        if topics[0] == topics[1] {
            return Err(err(format!(
                "--left-topic and --right-topic are the same topic {left_topic}"
            )));
        }
        let container = Container::open(path)?;
        // Types: known from a ROS 1 bag's index now, from an MCAP file's channels in the pass.
        let mut kinds: [Option<(Serialization, Kind)>; 2] = [None, None];
        if let Container::Ros1(bag) = &container {
            for (side, topic) in topics.iter().enumerate() {
                let types: Vec<&str> = bag
                    .connections
                    .iter()
                    .filter(|c| &c.1 == topic)
                    .map(|c| c.2.as_str())
                    .collect();
                let Some(first) = types.first() else {
                    return Err(err(unknown_topic(
                        topic,
                        SIDES[side],
                        bag.connections.iter().map(|c| (c.1.clone(), c.2.clone())),
                    )));
                };
                if types.iter().any(|t| t != first) {
                    return Err(err(format!(
                        "topic {topic} has messages of several types: {}",
                        types.join(", ")
                    )));
                }
                kinds[side] = Some((Serialization::Ros1, image_kind(topic, first).map_err(err)?));
            }
        }
        // Pass 1: every stamp.
        let mut times: [Vec<(usize, u64, u64)>; 2] = [Vec::new(), Vec::new()];
        let mut messages = container.messages(path, &topics, Keep::Header)?;
        loop {
            let counted = times[0].len() + times[1].len();
            let m = messages.next().map_err(|e| {
                err(format!(
                    "{e} (after {counted} messages of {left_topic} and {right_topic})"
                ))
            })?;
            let Some(m) = m else { break };
            let ser = match &kinds[m.side] {
                Some((ser, _)) => *ser,
                None => {
                    kinds[m.side]
                        .insert(mcap_kind(&messages, &topics[m.side]).map_err(err)?)
                        .0
                }
            };
            let ord = times[m.side].len();
            let stamp = rosmsg::stamp(&m.data, ser).map_err(|e| {
                let why = if m.data.len() == HEADER_BYTES {
                    format!(" (its header is not within the first {HEADER_BYTES} bytes)")
                } else {
                    String::new()
                };
                err(format!("topic {}, message {ord}: {e}{why}", topics[m.side]))
            })?;
            times[m.side].push((ord, stamp, m.log_time));
        }
        for side in 0..2 {
            if times[side].is_empty() {
                let listed: Vec<(String, String)> = match &messages {
                    Messages::Mcap { seen, .. } => {
                        seen.iter().map(|(t, (s, _))| (t.clone(), s.clone())).collect()
                    }
                    Messages::Ros1 { bag, .. } => bag
                        .connections
                        .iter()
                        .map(|c| (c.1.clone(), c.2.clone()))
                        .collect(),
                };
                let known = listed.iter().any(|(t, _)| t == &topics[side]);
                return Err(err(if known {
                    format!("topic {} has no messages", topics[side])
                } else {
                    unknown_topic(&topics[side], SIDES[side], listed.into_iter())
                }));
            }
        }
        let (Some(left_kind), Some(right_kind)) = (kinds[0], kinds[1]) else {
            return Err(err("internal: a topic's type was not found".into()));
        };
        // The header stamps, or the recording times when no message is stamped.
        let unstamped = times.iter().flatten().all(|&(_, s, _)| s == 0);
        let pick = |v: &[(usize, u64, u64)]| -> Vec<(usize, u64)> {
            v.iter()
                .map(|&(o, s, log)| (o, if unstamped { log } else { s }))
                .collect()
        };
        let pairing = pair_times(&pick(&times[0]), &pick(&times[1]));
        if pairing.pairs.is_empty() {
            return Err(err(format!(
                "no left message of {left_topic} has a right partner on {right_topic} ({} and {} messages; first stamps {} and {}): pairing is by header stamp, exact or within half a frame period",
                times[0].len(),
                times[1].len(),
                seconds(pick(&times[0])[0].1),
                seconds(pick(&times[1])[0].1),
            )));
        }
        let half = pairing.period_ns.map_or_else(
            || "exact match".to_owned(),
            |p| format!("{:.1} ms", p as f64 / 2e6),
        );
        let mut unpaired = Vec::new();
        for side in 0..2 {
            for &(ord, t) in &pairing.unpaired[side] {
                unpaired.push(Unpaired {
                    file: path.to_path_buf(),
                    reason: format!(
                        "{} message {ord} of {} (stamp {}) has no {} partner within half a frame period ({half})",
                        SIDES[side],
                        topics[side],
                        seconds(t),
                        SIDES[1 - side]
                    ),
                });
            }
        }
        let mut wanted = [HashMap::new(), HashMap::new()];
        for (index, p) in pairing.pairs.iter().enumerate() {
            if keep(index) {
                wanted[0].insert(p.ords[0], index);
                wanted[1].insert(p.ords[1], index);
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            messages: container.messages(path, &topics, Keep::Whole)?,
            topics,
            kinds: [left_kind, right_kind],
            plan: pairing.pairs,
            wanted,
            seen: [0, 0],
            pending: BTreeMap::new(),
            unpaired,
            period_ns: pairing.period_ns,
        })
    }

    /// [`BagStream::open`] for a source's options: the frames `every` and `max_frames` keep,
    /// and unpaired messages refused unless `allow_unpaired`.
    pub(super) fn open_for(
        path: &Path,
        left_topic: &str,
        right_topic: &str,
        o: &super::SourceOptions,
    ) -> Result<Self, CvError> {
        let every = o.every.max(1);
        let max = o.max_frames.unwrap_or(usize::MAX);
        let bag = Self::open(path, left_topic, right_topic, |i| {
            i % every == 0 && i / every < max
        })?;
        if !bag.unpaired.is_empty() && !o.allow_unpaired {
            let n = bag.unpaired.len();
            let first: Vec<&str> = bag.unpaired.iter().take(3).map(|u| u.reason.as_str()).collect();
            return Err(CvError::file(
                path,
                format!(
                    "{n} message(s) of {left_topic} and {right_topic} do not pair: {}{}",
                    first.join("; "),
                    if n > 3 { "; ..." } else { "" }
                ),
            ));
        }
        Ok(bag)
    }

    pub(super) fn path(&self) -> &Path {
        &self.path
    }

    pub(super) fn len(&self) -> usize {
        self.plan.len()
    }

    pub(super) fn unpaired(&self) -> &[Unpaired] {
        &self.unpaired
    }

    /// The frame rate of the left topic (from the median step between its stamps).
    pub(super) fn fps(&self) -> Option<f64> {
        self.period_ns.map(|p| 1e9 / p as f64)
    }

    /// Frame `index` (one `keep` accepted), `None` past the last pair.
    pub(super) fn frame(&mut self, index: usize, color: Color) -> Result<Option<BagFrame>, CvError> {
        let Some(plan) = self.plan.get(index).copied() else {
            return Ok(None);
        };
        // Frames passed over are never asked for again.
        self.pending = self.pending.split_off(&index);
        loop {
            if let Some([Some(_), Some(_)]) = self.pending.get(&index) {
                break;
            }
            let m = self.messages.next().map_err(|e| {
                CvError::file(
                    &self.path,
                    format!("{e} (reading frame {index} again: the file changed since it was opened?)"),
                )
            })?;
            let Some(m) = m else {
                return Err(CvError::file(
                    &self.path,
                    format!(
                        "frame {index}: the file ended before its messages (it changed since it was opened?)"
                    ),
                ));
            };
            let ord = self.seen[m.side];
            self.seen[m.side] += 1;
            if let Some(&f) = self.wanted[m.side].get(&ord) {
                if f >= index {
                    self.pending.entry(f).or_default()[m.side] = Some(m.data);
                }
            }
        }
        let [Some(l), Some(r)] = self.pending.remove(&index).unwrap_or_default() else {
            return Err(CvError::Invalid(format!("internal: frame {index} incomplete")));
        };
        let mut views = Vec::with_capacity(2);
        for (side, data) in [l, r].iter().enumerate() {
            let (ser, kind) = self.kinds[side];
            let what = || format!("topic {}, message {}", self.topics[side], plan.ords[side]);
            let (_, msg) = rosmsg::parse(data, ser, kind)
                .map_err(|e| CvError::file(&self.path, format!("{}: {e}", what())))?;
            let mat = rosmsg::to_mat(&msg, color)
                .map_err(|e| CvError::file(&self.path, format!("{}: {e}", what())))?;
            views.push(mat);
        }
        let right = views.pop().unwrap_or_default();
        let left = views.pop().unwrap_or_default();
        Ok(Some(BagFrame {
            name: plan.stamp_ns.to_string(),
            stamp_ns: plan.stamp_ns,
            left,
            right,
        }))
    }
}

/// The one `.mcap` file of a ROS 2 bag folder (`ros2 bag record` writes `NAME/NAME_0.mcap`
/// and `metadata.yaml`).
fn mcap_in_folder(dir: &Path) -> Result<PathBuf, CvError> {
    let entries = std::fs::read_dir(dir).map_err(|source| CvError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut found: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    let db3 = found.iter().any(|p| p.extension().is_some_and(|e| e == "db3"));
    found.retain(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap")));
    found.sort();
    match found.len() {
        1 => Ok(found.remove(0)),
        0 if db3 => Err(CvError::file(
            dir,
            "a ROS 2 bag in SQLite (.db3) is not read: record with `--storage mcap` or convert it with `ros2 bag convert` to MCAP",
        )),
        0 => Err(CvError::file(
            dir,
            "is a folder without an .mcap file: give a ROS 1 .bag or an MCAP file, or a ROS 2 bag folder holding one",
        )),
        n => Err(CvError::file(
            dir,
            format!(
                "holds {n} .mcap files (a split recording): give one of them ({})",
                found
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )),
    }
}

/// The message kind for a topic of ROS type `tp`, or the reason it is refused.
fn image_kind(topic: &str, tp: &str) -> Result<Kind, String> {
    Kind::of_type(tp)
        .ok_or_else(|| format!("topic {topic} is {tp}, not sensor_msgs/Image or sensor_msgs/CompressedImage"))
}

/// An MCAP topic's serialisation and kind, from its channel (seen by the pass).
fn mcap_kind(messages: &Messages, topic: &str) -> Result<(Serialization, Kind), String> {
    let Messages::Mcap { seen, .. } = messages else {
        return Err("internal: no type for a ROS 1 topic".into());
    };
    let Some((schema, encoding)) = seen.get(topic) else {
        return Err(format!("internal: topic {topic} not seen"));
    };
    let ser = match encoding.as_str() {
        "cdr" => Serialization::Cdr,
        "ros1" => Serialization::Ros1,
        other => {
            return Err(format!(
                "topic {topic}: message encoding '{other}' is not read (cdr, as ROS 2 writes, or ros1)"
            ))
        }
    };
    Ok((ser, image_kind(topic, schema)?))
}

fn unknown_topic(topic: &str, side: &str, listed: impl Iterator<Item = (String, String)>) -> String {
    let mut listed: Vec<String> = listed.map(|(t, ty)| format!("{t} ({ty})")).collect();
    listed.sort();
    listed.dedup();
    let flag = if side == "left" {
        "--left-topic"
    } else {
        "--right-topic"
    };
    if listed.is_empty() {
        format!("{flag} {topic}: the file has no topic with messages")
    } else {
        format!(
            "{flag} {topic}: no such topic; the file has: {}",
            listed.join(", ")
        )
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn at(times: &[u64]) -> Vec<(usize, u64)> {
        times.iter().copied().enumerate().collect()
    }

    #[test]
    fn exact_and_near_stamps_pair_a_dropped_frame_does_not() {
        // 10 Hz left; the right camera 3 ms late, its third frame dropped, one stray message.
        let l = at(&[1_000_000_000, 1_100_000_000, 1_200_000_000, 1_300_000_000]);
        let r = at(&[1_003_000_000, 1_103_000_000, 1_303_000_000, 1_360_000_000]);
        let p = pair_times(&l, &r);
        assert_eq!(p.period_ns, Some(100_000_000));
        let pairs: Vec<[usize; 2]> = p.pairs.iter().map(|x| x.ords).collect();
        assert_eq!(pairs, vec![[0, 0], [1, 1], [3, 2]]);
        assert_eq!(p.unpaired[0], vec![(2, 1_200_000_000)]);
        assert_eq!(p.unpaired[1], vec![(3, 1_360_000_000)]);
        // Half a period apart or more: never paired; exact always, even alone.
        let p = pair_times(&at(&[0, 100]), &at(&[50, 100]));
        assert_eq!(p.pairs.iter().map(|x| x.ords).collect::<Vec<_>>(), vec![[1, 1]]);
        let p = pair_times(&at(&[7]), &at(&[7]));
        assert_eq!(p.pairs.len(), 1);
        let p = pair_times(&at(&[7]), &at(&[8]));
        assert!(p.pairs.is_empty());
    }

    #[test]
    fn out_of_order_messages_pair_in_stamp_order() {
        let l = vec![(0, 300), (1, 100), (2, 200)];
        let r = vec![(0, 200), (1, 300), (2, 100)];
        let p = pair_times(&l, &r);
        let got: Vec<([usize; 2], u64)> = p.pairs.iter().map(|x| (x.ords, x.stamp_ns)).collect();
        assert_eq!(got, vec![([1, 2], 100), ([2, 0], 200), ([0, 1], 300)]);
    }

    #[test]
    fn a_bag_header_is_read_or_refused_by_reason() {
        let mut b = ROS1_MAGIC.to_vec();
        let field = |name: &str, value: &[u8]| {
            let mut f = ((name.len() + 1 + value.len()) as u32).to_le_bytes().to_vec();
            f.extend_from_slice(name.as_bytes());
            f.push(b'=');
            f.extend_from_slice(value);
            f
        };
        let mut header = field("op", &[3]);
        header.extend(field("index_pos", &4242u64.to_le_bytes()));
        b.extend_from_slice(&(header.len() as u32).to_le_bytes());
        b.extend_from_slice(&header);
        b.extend_from_slice(&8u32.to_le_bytes());
        b.extend_from_slice(b"        ");
        let start = b.len() as u64;
        assert_eq!(ros1_header(&b).unwrap(), (4242, start));
        for cut in ROS1_MAGIC.len()..b.len() - 8 {
            assert!(ros1_header(&b[..cut]).is_err(), "cut at {cut}");
        }
    }
}
