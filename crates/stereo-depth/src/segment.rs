//! Segments of the left image for the plane fill ([`crate::plane`]): OpenCV's graph-based
//! segmentation (Felzenszwalb-Huttenlocher, `ximgproc::createGraphSegmentation`), with a
//! small memo of recent results.
//!
//! The segmentation depends only on the image and its two settings, not on the matcher, yet
//! costs about as much as matching a KITTI pair; `stereo-depth tune` matches the same frames
//! with hundreds of parameter sets, and a few values of `k`. The memo keeps the last
//! [`MEMO_ENTRIES`] results, keyed by the image's size, the size it is segmented at, a hash of
//! its bytes and the settings;
//! a hit returns exactly what the segmentation would (it is deterministic), so the memo
//! changes the time, never the disparity.

use std::collections::hash_map::DefaultHasher;
use std::collections::VecDeque;
use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex};

use opencv::core::Mat;
use opencv::imgproc;
use opencv::prelude::*;
use opencv::ximgproc::{self, GraphSegmentationTrait};

use crate::error::{CvResultExt, DepthError};

/// Gaussian smoothing of the segmentation (OpenCV's default).
const SIGMA: f64 = 0.5;
/// Results kept: a pair and its mirror image at a few values of `k`.
pub const MEMO_ENTRIES: usize = 12;

/// The image's size, the size it is segmented at, its type, a hash of its bytes, `k`, the
/// smallest segment.
type Key = ((i32, i32), (i32, i32), i32, u64, u32, i32);
static MEMO: Mutex<VecDeque<(Key, Arc<Vec<i32>>)>> = Mutex::new(VecDeque::new());

/// Segment labels (row-major, one `>= 0` per pixel) of `image` (8-bit grey or BGR) brought
/// to `width` x `height` (the matching resolution), with the segmentation's `k` and smallest
/// segment `min_size_px`.
pub fn segment_labels(
    image: &Mat,
    width: i32,
    height: i32,
    k: f64,
    min_size_px: i32,
) -> Result<Arc<Vec<i32>>, DepthError> {
    // The memo is looked up on the image as given (its size is in the key), so a hit costs
    // no resize.
    let owned = if image.is_continuous() {
        None
    } else {
        Some(image.try_clone().ctx("cloning the left view")?)
    };
    let image = owned.as_ref().unwrap_or(image);
    let mut hasher = DefaultHasher::new();
    image.data_bytes().ctx("left view bytes")?.hash(&mut hasher);
    let key: Key = (
        (image.cols(), image.rows()),
        (width, height),
        image.typ(),
        hasher.finish(),
        (k as f32).to_bits(),
        min_size_px,
    );
    if let Ok(memo) = MEMO.lock() {
        if let Some((_, labels)) = memo.iter().find(|(k, _)| *k == key) {
            return Ok(Arc::clone(labels));
        }
    }
    let resized = if image.cols() != width || image.rows() != height {
        Some(crate::matcher::resize(image, width, height, imgproc::INTER_AREA)?)
    } else {
        None
    };
    let image = resized.as_ref().unwrap_or(image);
    let mut seg =
        ximgproc::create_graph_segmentation(SIGMA, k as f32, min_size_px).ctx("createGraphSegmentation")?;
    let mut labels = Mat::default();
    seg.process_image(image, &mut labels)
        .ctx("GraphSegmentation::processImage")?;
    let labels = if labels.is_continuous() {
        labels
    } else {
        labels.try_clone().ctx("cloning the segment labels")?
    };
    let labels = Arc::new(labels.data_typed::<i32>().ctx("segment labels")?.to_vec());
    if let Ok(mut memo) = MEMO.lock() {
        if memo.len() >= MEMO_ENTRIES {
            memo.pop_front();
        }
        memo.push_back((key, Arc::clone(&labels)));
    }
    Ok(labels)
}
