//! Lighting conditions of a video, from the mean brightness of its frames, for
//! `stereo-depth tune --auto --per-segment`.
//!
//! The rule: frames are taken in order; a frame whose mean grey level differs from the
//! mean of the current segment by more than `threshold` grey levels **and** is followed by
//! frames that agree with it (the next `min_len - 1` frames also differ from the current
//! segment by more than the threshold) starts a new segment. Isolated flashes (shorter than
//! `min_len` frames) stay in the segment around them.

/// A run of frames under one lighting condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Position of the first and one past the last frame in the brightness list.
    pub start: usize,
    pub end: usize,
    /// Mean grey level of the segment's frames (0..=255).
    pub mean_grey: f64,
}

/// Split `brightness` (one mean grey level per frame) into segments (see the module doc).
pub fn split(brightness: &[f64], threshold: f64, min_len: usize) -> Vec<Segment> {
    let min_len = min_len.max(1);
    let mut out = Vec::new();
    if brightness.is_empty() {
        return out;
    }
    let mut start = 0;
    let mut sum = brightness[0];
    let mut i = 1;
    while i < brightness.len() {
        let mean = sum / (i - start) as f64;
        let differs = |k: usize| (brightness[k] - mean).abs() > threshold;
        let lasting = i + min_len <= brightness.len() && (i..i + min_len).all(differs);
        if lasting {
            out.push(Segment {
                start,
                end: i,
                mean_grey: mean,
            });
            start = i;
            sum = 0.0;
        }
        sum += brightness[i];
        i += 1;
    }
    out.push(Segment {
        start,
        end: brightness.len(),
        mean_grey: sum / (brightness.len() - start) as f64,
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lasting_change_starts_a_segment_and_a_flash_does_not() {
        let mut b = vec![100.0; 10];
        b.extend(vec![160.0; 8]);
        b[4] = 200.0; // one-frame flash
        let s = split(&b, 20.0, 3);
        assert_eq!(s.len(), 2, "{s:?}");
        assert_eq!((s[0].start, s[0].end), (0, 10));
        assert_eq!((s[1].start, s[1].end), (10, 18));
        assert!((s[1].mean_grey - 160.0).abs() < 1e-9);
    }

    #[test]
    fn steady_light_is_one_segment() {
        let b: Vec<f64> = (0..30).map(|i| 90.0 + f64::from(i % 5)).collect();
        assert_eq!(split(&b, 15.0, 3).len(), 1);
        assert!(split(&[], 15.0, 3).is_empty());
    }
}
