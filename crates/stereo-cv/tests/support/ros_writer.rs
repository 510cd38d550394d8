//! Test-side writers of the files `stereo_cv::source` reads as ROS bags: the two image
//! messages in either serialisation, a ROS 1 bag (format 2.0, with chunks, per-chunk index data,
//! connection and chunk-info records: what `rosbag` and Python's `rosbags` need) and an MCAP
//! file through the `mcap` crate's writer. Shared by the tests of `stereo-cv` and `stereo-depth`
//! (`#[path]`), so that one definition of the layouts serves both.

#![allow(dead_code, clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::Path;

/// Which serialisation a message is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ser {
    /// ROS 1: little-endian, no padding, strings without NUL, `Header` with `seq`.
    Ros1,
    /// ROS 2's CDR: a 4-byte encapsulation header (little-endian), fields aligned to their size.
    Cdr,
}

struct Out {
    buf: Vec<u8>,
    ser: Ser,
}

impl Out {
    fn new(ser: Ser) -> Self {
        let buf = match ser {
            Ser::Ros1 => Vec::new(),
            Ser::Cdr => vec![0, 1, 0, 0],
        };
        Self { buf, ser }
    }
    fn u32(&mut self, v: u32) {
        if self.ser == Ser::Cdr {
            while !(self.buf.len() - 4).is_multiple_of(4) {
                self.buf.push(0);
            }
        }
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.buf.extend_from_slice(b);
    }
    fn string(&mut self, s: &str) {
        let mut b = s.as_bytes().to_vec();
        if self.ser == Ser::Cdr {
            b.push(0);
        }
        self.bytes(&b);
    }
    fn header(&mut self, stamp_ns: u64) {
        if self.ser == Ser::Ros1 {
            self.u32(7);
        }
        self.u32((stamp_ns / 1_000_000_000) as u32);
        self.u32((stamp_ns % 1_000_000_000) as u32);
        self.string("camera");
    }
}

/// A `sensor_msgs/Image`.
pub fn image_msg(
    ser: Ser,
    stamp_ns: u64,
    (width, height): (u32, u32),
    encoding: &str,
    step: u32,
    data: &[u8],
) -> Vec<u8> {
    let mut o = Out::new(ser);
    o.header(stamp_ns);
    o.u32(height);
    o.u32(width);
    o.string(encoding);
    o.buf.push(0);
    o.u32(step);
    o.bytes(data);
    o.buf
}

/// A `sensor_msgs/CompressedImage`.
pub fn compressed_msg(ser: Ser, stamp_ns: u64, format: &str, data: &[u8]) -> Vec<u8> {
    let mut o = Out::new(ser);
    o.header(stamp_ns);
    o.string(format);
    o.bytes(data);
    o.buf
}

/// One message to write: its topic, ROS 1 type name (`sensor_msgs/Image`), recording time
/// and serialised bytes.
#[derive(Debug, Clone)]
pub struct BagMsg {
    pub topic: String,
    pub type_name: String,
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

const HEADER_DEF: &str = "\n================================================================================\nMSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n";
const HEADER_DEF2: &str = "\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

/// `(md5sum, definition without the Header part)` of a ROS 1 type.
fn ros1_type(name: &str) -> (&'static str, &'static str) {
    match name {
        "sensor_msgs/Image" => (
            "060021388200f6f0f447d0fcd9c64743",
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
        ),
        "sensor_msgs/CompressedImage" => (
            "8f7a12909da2c9d3332d540a0977563f",
            "std_msgs/Header header\nstring format\nuint8[] data\n",
        ),
        // Anything else (a topic the tests must refuse by type): a plain string message.
        _ => ("992ce8a1687cec8c8bd883ec73ca41d1", "string data\n"),
    }
}

fn field(name: &str, value: &[u8]) -> Vec<u8> {
    let mut f = ((name.len() + 1 + value.len()) as u32).to_le_bytes().to_vec();
    f.extend_from_slice(name.as_bytes());
    f.push(b'=');
    f.extend_from_slice(value);
    f
}

fn record(out: &mut Vec<u8>, header: &[Vec<u8>], data: &[u8]) {
    let header: Vec<u8> = header.concat();
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
}

fn time(ns: u64) -> [u8; 8] {
    let mut t = [0u8; 8];
    t[..4].copy_from_slice(&((ns / 1_000_000_000) as u32).to_le_bytes());
    t[4..].copy_from_slice(&((ns % 1_000_000_000) as u32).to_le_bytes());
    t
}

fn connection_record(out: &mut Vec<u8>, id: u32, topic: &str, type_name: &str) {
    let (md5, def) = ros1_type(type_name);
    let def = if def.contains("Header") {
        format!("{def}{HEADER_DEF}")
    } else {
        def.to_owned()
    };
    let data = [
        field("topic", topic.as_bytes()),
        field("type", type_name.as_bytes()),
        field("md5sum", md5.as_bytes()),
        field("message_definition", def.as_bytes()),
    ]
    .concat();
    record(
        out,
        &[
            field("op", &[7]),
            field("conn", &id.to_le_bytes()),
            field("topic", topic.as_bytes()),
        ],
        &data,
    );
}

/// Write a ROS 1 bag (format 2.0, uncompressed chunks of about `chunk_bytes`).
pub fn write_ros1_bag(path: &Path, msgs: &[BagMsg], chunk_bytes: usize) {
    let mut conns: Vec<(String, String)> = Vec::new();
    for m in msgs {
        if !conns.iter().any(|c| c.0 == m.topic) {
            conns.push((m.topic.clone(), m.type_name.clone()));
        }
    }
    let conn_of = |topic: &str| conns.iter().position(|c| c.0 == topic).unwrap() as u32;
    let mut file = b"#ROSBAG V2.0\n".to_vec();
    let header_at = file.len();
    // The bag header, padded to 4096 bytes as rosbag writes it; rewritten at the end.
    let bag_header = |index_pos: u64, chunks: u32| {
        let mut h = Vec::new();
        let fields = [
            field("op", &[3]),
            field("index_pos", &index_pos.to_le_bytes()),
            field("conn_count", &(conns.len() as u32).to_le_bytes()),
            field("chunk_count", &chunks.to_le_bytes()),
        ];
        let len: usize = fields.iter().map(Vec::len).sum();
        record(&mut h, &fields, &vec![b' '; 4096 - len - 8]);
        h
    };
    file.extend(bag_header(0, 0));
    let mut written = vec![false; conns.len()];
    // (chunk position, start, end, per-connection counts)
    let mut chunk_infos: Vec<(u64, u64, u64, BTreeMap<u32, u32>)> = Vec::new();
    let mut i = 0;
    while i < msgs.len() {
        let mut chunk = Vec::new();
        let mut index: BTreeMap<u32, Vec<(u64, u32)>> = BTreeMap::new();
        let (mut start, mut end) = (u64::MAX, 0);
        while i < msgs.len() && (chunk.is_empty() || chunk.len() < chunk_bytes) {
            let m = &msgs[i];
            let c = conn_of(&m.topic);
            if !written[c as usize] {
                connection_record(&mut chunk, c, &m.topic, &m.type_name);
                written[c as usize] = true;
            }
            index
                .entry(c)
                .or_default()
                .push((m.log_time_ns, chunk.len() as u32));
            record(
                &mut chunk,
                &[
                    field("op", &[2]),
                    field("conn", &c.to_le_bytes()),
                    field("time", &time(m.log_time_ns)),
                ],
                &m.data,
            );
            start = start.min(m.log_time_ns);
            end = end.max(m.log_time_ns);
            i += 1;
        }
        let pos = file.len() as u64;
        record(
            &mut file,
            &[
                field("op", &[5]),
                field("compression", b"none"),
                field("size", &(chunk.len() as u32).to_le_bytes()),
            ],
            &chunk,
        );
        let mut counts = BTreeMap::new();
        for (c, entries) in &index {
            let mut data = Vec::new();
            for (t, off) in entries {
                data.extend_from_slice(&time(*t));
                data.extend_from_slice(&off.to_le_bytes());
            }
            record(
                &mut file,
                &[
                    field("op", &[4]),
                    field("ver", &1u32.to_le_bytes()),
                    field("conn", &c.to_le_bytes()),
                    field("count", &(entries.len() as u32).to_le_bytes()),
                ],
                &data,
            );
            counts.insert(*c, entries.len() as u32);
        }
        chunk_infos.push((pos, start, end, counts));
    }
    let index_pos = file.len() as u64;
    for (c, (topic, type_name)) in conns.iter().enumerate() {
        connection_record(&mut file, c as u32, topic, type_name);
    }
    for (pos, start, end, counts) in &chunk_infos {
        let mut data = Vec::new();
        for (c, n) in counts {
            data.extend_from_slice(&c.to_le_bytes());
            data.extend_from_slice(&n.to_le_bytes());
        }
        record(
            &mut file,
            &[
                field("op", &[6]),
                field("ver", &1u32.to_le_bytes()),
                field("chunk_pos", &pos.to_le_bytes()),
                field("start_time", &time(*start)),
                field("end_time", &time(*end)),
                field("count", &(counts.len() as u32).to_le_bytes()),
            ],
            &data,
        );
    }
    let header = bag_header(index_pos, chunk_infos.len() as u32);
    file[header_at..header_at + header.len()].copy_from_slice(&header);
    std::fs::write(path, file).unwrap();
}

/// Write an MCAP file (zstd chunks, the `mcap` crate's defaults) as ROS 2 records one: schemas
/// `sensor_msgs/msg/Image` in `ros2msg`, messages in `cdr`. With `ros1`, ROS 1 schemas and
/// messages (`ros1msg` / `ros1`) instead.
pub fn write_mcap(path: &Path, msgs: &[BagMsg], ros1: bool) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    for (seq, m) in msgs.iter().enumerate() {
        let id = match channels.get(&m.topic) {
            Some(&id) => id,
            None => {
                let (_, def) = ros1_type(&m.type_name);
                let (schema_name, encoding, msg_encoding, def) = if ros1 {
                    (
                        m.type_name.clone(),
                        "ros1msg",
                        "ros1",
                        format!("{def}{HEADER_DEF}"),
                    )
                } else {
                    (
                        m.type_name.replacen('/', "/msg/", 1),
                        "ros2msg",
                        "cdr",
                        format!("{def}{HEADER_DEF2}"),
                    )
                };
                let schema = w.add_schema(&schema_name, encoding, def.as_bytes()).unwrap();
                let id = w
                    .add_channel(schema, &m.topic, msg_encoding, &BTreeMap::new())
                    .unwrap();
                channels.insert(m.topic.clone(), id);
                id
            }
        };
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: seq as u32,
                log_time: m.log_time_ns,
                publish_time: m.log_time_ns,
            },
            &m.data,
        )
        .unwrap();
    }
    w.finish().unwrap();
}
