//! Where a real robot's observation image comes from when it is not a
//! live stream: a PNG file, or a folder of PNGs taken in turn (for
//! offline tests and dry runs).

use std::path::{Path, PathBuf};

use pa_core::Image;

use crate::RobotError;

/// A source of camera frames.
pub struct ImageSource {
    files: Vec<PathBuf>,
    next: usize,
}

impl ImageSource {
    /// Frames from `path`: one image file, or every PNG in a folder, in name order, one per observation (the last repeats).
    pub fn open(path: &Path) -> Result<Self, RobotError> {
        let files = if path.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(path)?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.extension()
                        .and_then(|e| e.to_str())
                        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
                })
                .collect();
            files.sort();
            files
        } else {
            vec![path.to_path_buf()]
        };
        if files.is_empty() {
            return Err(RobotError::Camera(format!(
                "{}: no PNG images",
                path.display()
            )));
        }
        Ok(Self { files, next: 0 })
    }

    /// The next frame.
    pub fn frame(&mut self) -> Result<Image, RobotError> {
        let path = &self.files[self.next.min(self.files.len() - 1)];
        self.next += 1;
        let img = image::open(path)
            .map_err(|e| RobotError::Camera(format!("{}: {e}", path.display())))?
            .to_rgb8();
        Ok(Image {
            width: img.width(),
            height: img.height(),
            rgb: img.into_raw(),
        })
    }
}
