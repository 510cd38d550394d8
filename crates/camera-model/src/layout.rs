//! Side-by-side frame layouts: where the left and right views sit inside one wide frame.
//!
//! File format (TOML), in pixels of the side-by-side frame:
//! ```toml
//! [left]
//! x = 60
//! y = 160
//! width = 1200
//! height = 750
//!
//! [right]
//! x = 1340
//! y = 160
//! width = 1200
//! height = 750
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{ImageSize, ModelError, PixelRect};

/// One crop rectangle of a side-by-side frame, in pixels of that frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CropRect {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

impl CropRect {
    pub fn to_pixel_rect(&self) -> PixelRect {
        PixelRect::new(
            self.x as i32,
            self.y as i32,
            self.width as i32,
            self.height as i32,
        )
    }

    pub fn size(&self) -> ImageSize {
        ImageSize {
            width: self.width,
            height: self.height,
        }
    }

    /// Parse `X,Y,W,H` (as given on a command line).
    pub fn parse(text: &str) -> Result<Self, String> {
        let v: [u32; 4] = parse_xywh(text, "a non-negative integer")?;
        Ok(Self {
            x: v[0],
            y: v[1],
            width: v[2],
            height: v[3],
        })
    }
}

/// `X,Y,W,H` as four numbers of type `T` (`what` names it in the error: "an integer").
pub fn parse_xywh<T: std::str::FromStr + Default + Copy>(text: &str, what: &str) -> Result<[T; 4], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 4 {
        return Err(format!("expected X,Y,W,H (four integers), got '{text}'"));
    }
    let mut v = [T::default(); 4];
    for (slot, p) in v.iter_mut().zip(&parts) {
        *slot = p
            .parse()
            .map_err(|_| format!("expected {what}, got '{p}' in '{text}'"))?;
    }
    Ok(v)
}

/// Where the left and right views sit in a side-by-side frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SbsLayout {
    pub left: CropRect,
    pub right: CropRect,
}

impl SbsLayout {
    /// Read a layout file and check that both views have the same, non-zero size.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let err = |message: String| ModelError::Layout {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read layout file: {e}")))?;
        let layout: SbsLayout = toml::from_str(&text).map_err(|e| {
            err(format!(
                "not a valid layout ([left] and [right] tables with x, y, width, height): {e}"
            ))
        })?;
        layout.check_shape().map_err(err)?;
        Ok(layout)
    }

    /// Serialise as the TOML layout file format.
    pub fn to_toml(&self) -> String {
        format!(
            "# Side-by-side layout: crop rectangles in pixels of the side-by-side frame.\n[left]\nx = {}\ny = {}\nwidth = {}\nheight = {}\n\n[right]\nx = {}\ny = {}\nwidth = {}\nheight = {}\n",
            self.left.x, self.left.y, self.left.width, self.left.height, self.right.x, self.right.y, self.right.width, self.right.height
        )
    }

    /// Both views have the same positive size.
    pub fn check_shape(&self) -> Result<(), String> {
        if self.left.width == 0 || self.left.height == 0 {
            return Err(format!(
                "[left] is empty ({}x{})",
                self.left.width, self.left.height
            ));
        }
        if self.left.width != self.right.width || self.left.height != self.right.height {
            return Err(format!(
                "[left] is {}x{} but [right] is {}x{}: the two views must have the same size",
                self.left.width, self.left.height, self.right.width, self.right.height
            ));
        }
        Ok(())
    }

    /// Check the layout against an actual frame size: both rectangles inside the frame.
    pub fn check_frame(&self, frame: ImageSize) -> Result<(), String> {
        self.check_shape()?;
        for (name, r) in [("left", self.left), ("right", self.right)] {
            if !r.to_pixel_rect().fits_in(frame) {
                return Err(format!(
                    "[{name}] rectangle x={} y={} {}x{} does not fit in the {frame} frame",
                    r.x, r.y, r.width, r.height
                ));
            }
        }
        Ok(())
    }

    /// Size of each view.
    pub fn view_size(&self) -> ImageSize {
        self.left.size()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_views_of_different_size() {
        let l = SbsLayout {
            left: CropRect {
                x: 0,
                y: 0,
                width: 10,
                height: 10,
            },
            right: CropRect {
                x: 10,
                y: 0,
                width: 11,
                height: 10,
            },
        };
        assert!(l.check_shape().is_err());
    }

    #[test]
    fn rejects_rectangle_outside_frame() {
        let l = SbsLayout {
            left: CropRect {
                x: 60,
                y: 160,
                width: 1200,
                height: 750,
            },
            right: CropRect {
                x: 1340,
                y: 160,
                width: 1200,
                height: 750,
            },
        };
        assert!(l
            .check_frame(ImageSize {
                width: 2600,
                height: 1000
            })
            .is_ok());
        assert!(l
            .check_frame(ImageSize {
                width: 2500,
                height: 1000
            })
            .is_err());
    }

    #[test]
    fn toml_round_trip() {
        let l = SbsLayout {
            left: CropRect {
                x: 1,
                y: 2,
                width: 3,
                height: 4,
            },
            right: CropRect {
                x: 5,
                y: 6,
                width: 3,
                height: 4,
            },
        };
        let back: SbsLayout = toml::from_str(&l.to_toml()).unwrap();
        assert_eq!(back, l);
    }
}
