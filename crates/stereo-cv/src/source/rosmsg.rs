//! The two ROS image messages the bag source reads, parsed by hand: `sensor_msgs/Image` and
//! `sensor_msgs/CompressedImage`, in the ROS 1 serialisation (little-endian, no padding,
//! strings as a `u32` length and bytes) or in CDR as ROS 2 writes it (a 4-byte encapsulation
//! header, then fields aligned to their size from the end of that header, strings with a
//! terminating NUL counted in their length). Every read is bounds-checked: a damaged message
//! is an error (the caller names the file, the topic and the message), never a panic.

use opencv::core::{Mat, Scalar, Vector, CV_16UC1, CV_8UC1, CV_8UC3, CV_8UC4};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;

use super::Color;

/// How a message's bytes are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Serialization {
    /// ROS 1 (`.bag` files, and MCAP channels with message encoding `ros1`).
    Ros1,
    /// CDR (MCAP channels with message encoding `cdr`, as ROS 2 records them).
    Cdr,
}

/// Which of the two image messages a topic carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    Raw,
    Compressed,
}

impl Kind {
    /// The kind for a ROS type name (`sensor_msgs/Image`, ROS 2's `sensor_msgs/msg/Image`).
    pub(super) fn of_type(name: &str) -> Option<Kind> {
        match name {
            "sensor_msgs/Image" | "sensor_msgs/msg/Image" => Some(Kind::Raw),
            "sensor_msgs/CompressedImage" | "sensor_msgs/msg/CompressedImage" => Some(Kind::Compressed),
            _ => None,
        }
    }
}

/// The raw encodings read (`sensor_msgs/image_encodings`; `8UC1` / `8UC3` as cv_bridge
/// writes mono8 / bgr8).
pub(super) const ENCODINGS: &str = "mono8, mono16, bgr8, rgb8, bgra8, rgba8 (and 8UC1, 8UC3)";

/// A parsed image message, borrowing its pixels from the message bytes.
#[derive(Debug)]
pub(super) enum ImageMsg<'a> {
    Raw {
        height: u32,
        width: u32,
        encoding: String,
        big_endian: bool,
        step: u32,
        data: &'a [u8],
    },
    Compressed {
        format: String,
        data: &'a [u8],
    },
}

/// A bounds-checked reader over one message.
struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
    little: bool,
    /// CDR aligns each primitive to its size (from the start of `buf`); ROS 1 does not.
    align: bool,
}

impl<'a> Cursor<'a> {
    fn new(data: &'a [u8], ser: Serialization) -> Result<Self, String> {
        match ser {
            Serialization::Ros1 => Ok(Self {
                buf: data,
                pos: 0,
                little: true,
                align: false,
            }),
            Serialization::Cdr => {
                let head = data
                    .get(..4)
                    .ok_or_else(|| format!("{} bytes: too short for a CDR message", data.len()))?;
                let little = match (head[0], head[1]) {
                    (0, 1) => true,
                    (0, 0) => false,
                    (a, b) => {
                        return Err(format!(
                            "CDR encapsulation {a:02x} {b:02x} is not plain CDR (00 00 or 00 01)"
                        ))
                    }
                };
                Ok(Self {
                    buf: &data[4..],
                    pos: 0,
                    little,
                    align: true,
                })
            }
        }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        match end {
            Some(end) => {
                let s = &self.buf[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            None => Err(format!(
                "the message ends inside its {what} (needs {n} bytes at offset {}, has {})",
                self.pos,
                self.buf.len()
            )),
        }
    }

    fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.take(1, what)?[0])
    }

    fn u32(&mut self, what: &str) -> Result<u32, String> {
        if self.align {
            let pad = (4 - self.pos % 4) % 4;
            self.take(pad, what)?;
        }
        let b = self.take(4, what)?;
        let b = [b[0], b[1], b[2], b[3]];
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    fn bytes(&mut self, what: &str) -> Result<&'a [u8], String> {
        let n = self.u32(what)? as usize;
        self.take(n, what)
    }

    fn string(&mut self, what: &str) -> Result<String, String> {
        let mut b = self.bytes(what)?;
        if self.align {
            // CDR counts the terminating NUL.
            if let Some((0, rest)) = b.split_last() {
                b = rest;
            }
        }
        String::from_utf8(b.to_vec()).map_err(|_| format!("its {what} is not UTF-8 text"))
    }

    /// `std_msgs/Header`: the stamp in ns; the frame id is passed over.
    fn header(&mut self) -> Result<u64, String> {
        if !self.align {
            self.u32("header seq")?;
        }
        let sec = self.u32("header stamp")?;
        let nsec = self.u32("header stamp")?;
        self.string("header frame_id")?;
        if self.align && sec > i32::MAX as u32 {
            return Err(format!("header stamp: negative seconds ({})", sec as i32));
        }
        if nsec >= 1_000_000_000 {
            return Err(format!("header stamp: {nsec} ns is not below one second"));
        }
        Ok(u64::from(sec) * 1_000_000_000 + u64::from(nsec))
    }
}

/// The header stamp of a message, ns (read without the pixels, for pairing).
pub(super) fn stamp(data: &[u8], ser: Serialization) -> Result<u64, String> {
    Cursor::new(data, ser)?.header()
}

/// Parse a message of `kind`: its stamp (ns) and image.
pub(super) fn parse(data: &[u8], ser: Serialization, kind: Kind) -> Result<(u64, ImageMsg<'_>), String> {
    let mut c = Cursor::new(data, ser)?;
    let stamp = c.header()?;
    let msg = match kind {
        Kind::Raw => {
            let height = c.u32("height")?;
            let width = c.u32("width")?;
            let encoding = c.string("encoding")?;
            let big_endian = c.u8("is_bigendian")? != 0;
            let step = c.u32("step")?;
            let data = c.bytes("data")?;
            ImageMsg::Raw {
                height,
                width,
                encoding,
                big_endian,
                step,
                data,
            }
        }
        Kind::Compressed => {
            let format = c.string("format")?;
            let data = c.bytes("data")?;
            ImageMsg::Compressed { format, data }
        }
    };
    Ok((stamp, msg))
}

fn cv(e: opencv::Error) -> String {
    format!("OpenCV: {e}")
}

/// The image as an 8-bit Mat of 1, 3 (BGR) or 4 (BGRA) channels; the source's
/// colour conversion does the rest. `mono16` keeps its high byte (as OpenCV reads a 16-bit PNG
/// into 8 bits); compressed images are decoded by `imdecode` in `color`.
pub(super) fn to_mat(msg: &ImageMsg<'_>, color: Color) -> Result<Mat, String> {
    match msg {
        ImageMsg::Compressed { format, data } => decode(format, data, color),
        ImageMsg::Raw {
            height,
            width,
            encoding,
            big_endian,
            step,
            data,
        } => {
            // RGB orders are converted once, straight to what the caller asked for (BGR or
            // grey); the other encodings are converted, if at all, by the reader.
            let (typ, bytes_per_px, swap) = match (encoding.as_str(), color) {
                ("mono8" | "8UC1", _) => (CV_8UC1, 1, None),
                ("mono16", _) => (CV_16UC1, 2, None),
                ("bgr8" | "8UC3", _) => (CV_8UC3, 3, None),
                ("rgb8", Color::Bgr) => (CV_8UC3, 3, Some(imgproc::COLOR_RGB2BGR)),
                ("rgb8", Color::Grey) => (CV_8UC3, 3, Some(imgproc::COLOR_RGB2GRAY)),
                ("bgra8", _) => (CV_8UC4, 4, None),
                ("rgba8", Color::Bgr) => (CV_8UC4, 4, Some(imgproc::COLOR_RGBA2BGRA)),
                ("rgba8", Color::Grey) => (CV_8UC4, 4, Some(imgproc::COLOR_RGBA2GRAY)),
                (other, _) => {
                    return Err(format!(
                        "image encoding '{other}' is not supported (supported: {ENCODINGS})"
                    ))
                }
            };
            let (h, w, step) = (*height as usize, *width as usize, *step as usize);
            if h == 0 || w == 0 {
                return Err(format!("the image is {w}x{h}: empty"));
            }
            if *height > i32::MAX as u32 || *width > i32::MAX as u32 {
                return Err(format!("the image is {w}x{h}: too large"));
            }
            let row = w
                .checked_mul(bytes_per_px)
                .ok_or_else(|| format!("the image is {w}x{h}: too large"))?;
            if step < row {
                return Err(format!(
                    "step {step} is shorter than a row of {w} {encoding} pixels ({row} bytes)"
                ));
            }
            let need = step
                .checked_mul(h)
                .ok_or_else(|| format!("the image is {w}x{h}: too large"))?;
            if data.len() < need {
                return Err(format!(
                    "{} bytes of pixels, {w}x{h} {encoding} with step {step} needs {need}",
                    data.len()
                ));
            }
            let out_type = if typ == CV_16UC1 { CV_8UC1 } else { typ };
            let mut m = Mat::new_rows_cols_with_default(h as i32, w as i32, out_type, Scalar::all(0.0))
                .map_err(cv)?;
            let dst = m.data_bytes_mut().map_err(cv)?;
            let out_row = if typ == CV_16UC1 { w } else { row };
            for (y, out) in dst.chunks_exact_mut(out_row).enumerate().take(h) {
                let src = &data[y * step..y * step + row];
                if typ == CV_16UC1 {
                    // The high byte of each 16-bit value.
                    let hi = if *big_endian { 0 } else { 1 };
                    for (o, px) in out.iter_mut().zip(src.chunks_exact(2)) {
                        *o = px[hi];
                    }
                } else {
                    out.copy_from_slice(src);
                }
            }
            match swap {
                Some(code) => {
                    let mut bgr = Mat::default();
                    imgproc::cvt_color(&m, &mut bgr, code, 0).map_err(cv)?;
                    Ok(bgr)
                }
                None => Ok(m),
            }
        }
    }
}

/// A `CompressedImage`'s PNG or JPEG bytes decoded as `imread` would decode the file.
fn decode(format: &str, data: &[u8], color: Color) -> Result<Mat, String> {
    if format.contains("compressedDepth") {
        return Err(format!(
            "format '{format}' is a depth image (compressedDepth), not a camera image"
        ));
    }
    if crate::io::jpeg_cut_short(data, &data[data.len().saturating_sub(crate::io::JPEG_TAIL)..]) {
        return Err(format!(
            "truncated JPEG (format '{format}', {} bytes): no end-of-image marker",
            data.len()
        ));
    }
    let flags = match color {
        Color::Bgr => imgcodecs::IMREAD_COLOR,
        Color::Grey => imgcodecs::IMREAD_GRAYSCALE,
    };
    let m = imgcodecs::imdecode(&Vector::<u8>::from_slice(data), flags).map_err(cv)?;
    if m.empty() {
        return Err(format!(
            "format '{format}', {} bytes: not an image OpenCV can decode (PNG or JPEG expected)",
            data.len()
        ));
    }
    Ok(m)
}

#[cfg(test)]
#[path = "../../tests/support/ros_writer.rs"]
mod ros_writer;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    mod write {
        use super::super::ros_writer::{compressed_msg, image_msg, Ser};
        use super::Serialization;
        fn ser(s: Serialization) -> Ser {
            match s {
                Serialization::Ros1 => Ser::Ros1,
                Serialization::Cdr => Ser::Cdr,
            }
        }
        pub fn image(
            s: Serialization,
            stamp: u64,
            size: (u32, u32),
            enc: &str,
            step: u32,
            data: &[u8],
        ) -> Vec<u8> {
            image_msg(ser(s), stamp, size, enc, step, data)
        }
        pub fn compressed(s: Serialization, stamp: u64, format: &str, data: &[u8]) -> Vec<u8> {
            compressed_msg(ser(s), stamp, format, data)
        }
    }

    #[test]
    fn both_serialisations_read_back_and_every_cut_is_an_error() {
        let px: Vec<u8> = (0..2 * 3 * 3).map(|i| i as u8).collect();
        for ser in [Serialization::Ros1, Serialization::Cdr] {
            let msg = write::image(ser, 12_000_000_345, (3, 2), "rgb8", 9, &px);
            let (stamp, img) = parse(&msg, ser, Kind::Raw).unwrap();
            assert_eq!(stamp, 12_000_000_345);
            let m = to_mat(&img, Color::Bgr).unwrap();
            assert_eq!((m.cols(), m.rows(), m.channels()), (3, 2, 3));
            // rgb8 -> BGR: the first pixel (0, 1, 2) becomes (2, 1, 0).
            assert_eq!(&m.data_bytes().unwrap()[..3], &[2, 1, 0]);
            for cut in 0..msg.len() {
                assert!(
                    parse(&msg[..cut], ser, Kind::Raw).is_err(),
                    "{ser:?} cut at {cut}"
                );
            }
            let c = write::compressed(ser, 5, "png", &[1, 2, 3]);
            let (stamp, img) = parse(&c, ser, Kind::Compressed).unwrap();
            assert_eq!(stamp, 5);
            let e = to_mat(&img, Color::Bgr).unwrap_err();
            assert!(e.contains("not an image OpenCV can decode"), "{e}");
        }
    }

    #[test]
    fn rgb_orders_asked_for_in_grey_are_the_grey_of_their_bgr_image() {
        let (w, h) = (37usize, 5usize);
        for (encoding, channels, to_grey) in [
            ("rgb8", 3usize, imgproc::COLOR_BGR2GRAY),
            ("rgba8", 4, imgproc::COLOR_BGRA2GRAY),
        ] {
            let px: Vec<u8> = (0..w * h * channels).map(|i| (i * 37 % 251) as u8).collect();
            let msg = write::image(
                Serialization::Cdr,
                1,
                (w as u32, h as u32),
                encoding,
                (w * channels) as u32,
                &px,
            );
            let (_, img) = parse(&msg, Serialization::Cdr, Kind::Raw).unwrap();
            let bgr = to_mat(&img, Color::Bgr).unwrap();
            let mut expected = Mat::default();
            imgproc::cvt_color(&bgr, &mut expected, to_grey, 0).unwrap();
            let grey = to_mat(&img, Color::Grey).unwrap();
            assert_eq!(grey.channels(), 1, "{encoding}");
            assert_eq!(
                grey.data_bytes().unwrap(),
                expected.data_bytes().unwrap(),
                "{encoding}"
            );
        }
    }

    #[test]
    fn unknown_encodings_and_short_pixels_are_refused_by_name() {
        let msg = write::image(Serialization::Ros1, 1, (2, 2), "bayer_rggb8", 2, &[0; 4]);
        let (_, img) = parse(&msg, Serialization::Ros1, Kind::Raw).unwrap();
        let e = to_mat(&img, Color::Bgr).unwrap_err();
        assert!(
            e.contains("'bayer_rggb8' is not supported") && e.contains("mono16"),
            "{e}"
        );
        let msg = write::image(Serialization::Cdr, 1, (4, 4), "mono8", 4, &[0; 15]);
        let (_, img) = parse(&msg, Serialization::Cdr, Kind::Raw).unwrap();
        let e = to_mat(&img, Color::Grey).unwrap_err();
        assert!(e.contains("15 bytes of pixels"), "{e}");
        let msg = write::image(
            Serialization::Cdr,
            1,
            (2, 1),
            "mono16",
            4,
            &[0x34, 0x12, 0xff, 0xab],
        );
        let (_, img) = parse(&msg, Serialization::Cdr, Kind::Raw).unwrap();
        let m = to_mat(&img, Color::Grey).unwrap();
        assert_eq!(m.data_bytes().unwrap(), &[0x12, 0xab]);
    }
}
