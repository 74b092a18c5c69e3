//! A calibrated pinhole camera: intrinsics in pixels, pose in the world.

use glam::{DMat3, DMat4, DVec2, DVec3};
use serde::{Deserialize, Serialize};

/// A pinhole camera with the OpenCV axis convention (x right, y down, z forward).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PinholeCamera {
    /// Image width in pixels.
    pub width_px: u32,
    /// Image height in pixels.
    pub height_px: u32,
    /// Focal length along x in pixels.
    pub fx_px: f64,
    /// Focal length along y in pixels.
    pub fy_px: f64,
    /// Principal point x in pixels.
    pub cx_px: f64,
    /// Principal point y in pixels.
    pub cy_px: f64,
    /// Extrinsics: the camera's pose in the world (camera to world), metres.
    pub world_from_camera: DMat4,
}

impl PinholeCamera {
    /// A camera at `eye` looking at `target` with the world's `up` direction
    /// roughly up in the image, with a horizontal field of view in radians.
    pub fn looking_at(
        width_px: u32,
        height_px: u32,
        horizontal_fov_rad: f64,
        eye: DVec3,
        target: DVec3,
        up: DVec3,
    ) -> Self {
        let forward = (target - eye).normalize();
        let right = forward.cross(up).normalize();
        let down = forward.cross(right);
        let rotation = DMat3::from_cols(right, down, forward);
        let fx = Self::focal_px_for_fov(width_px, horizontal_fov_rad);
        Self {
            width_px,
            height_px,
            fx_px: fx,
            fy_px: fx,
            cx_px: width_px as f64 / 2.0,
            cy_px: height_px as f64 / 2.0,
            world_from_camera: DMat4::from_mat3_translation(rotation, eye),
        }
    }

    /// The focal length, pixels, that gives an image `width_px` wide a
    /// horizontal field of view of `horizontal_fov_rad`.
    pub fn focal_px_for_fov(width_px: u32, horizontal_fov_rad: f64) -> f64 {
        width_px as f64 / 2.0 / (horizontal_fov_rad / 2.0).tan()
    }

    /// The horizontal field of view, radians.
    pub fn horizontal_fov_rad(&self) -> f64 {
        2.0 * (self.width_px as f64 / (2.0 * self.fx_px)).atan()
    }

    /// World point in camera coordinates (metres, z is depth).
    pub fn to_camera(&self, p_world: DVec3) -> DVec3 {
        self.world_from_camera.inverse().transform_point3(p_world)
    }

    /// Pixel coordinates of a world point and its depth in metres, or `None`
    /// when the point is behind the camera.
    pub fn project(&self, p_world: DVec3) -> Option<(DVec2, f64)> {
        let p = self.to_camera(p_world);
        if p.z <= 1e-6 {
            return None;
        }
        Some((
            DVec2::new(
                self.fx_px * p.x / p.z + self.cx_px,
                self.fy_px * p.y / p.z + self.cy_px,
            ),
            p.z,
        ))
    }

    /// Whether a pixel position lies inside the image.
    pub fn in_image(&self, px: DVec2) -> bool {
        px.x >= 0.0 && px.y >= 0.0 && px.x < self.width_px as f64 && px.y < self.height_px as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projects_through_the_intrinsics() {
        let cam = PinholeCamera::looking_at(
            256,
            256,
            std::f64::consts::FRAC_PI_2,
            DVec3::ZERO,
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::Z,
        );
        // 90 degree fov on 256 px: fx = 128.
        assert!((cam.fx_px - 128.0).abs() < 1e-9);
        // The target projects to the principal point.
        let (c, depth) = cam.project(DVec3::new(2.0, 0.0, 0.0)).unwrap();
        assert!((c - DVec2::new(128.0, 128.0)).length() < 1e-9);
        assert!((depth - 2.0).abs() < 1e-12);
        // A point to the camera's left (+y in the world) lands left of centre,
        // a point above lands above: u = fx * x / z + cx.
        let (l, _) = cam.project(DVec3::new(2.0, 1.0, 0.0)).unwrap();
        assert!(
            (l - DVec2::new(128.0 - 64.0, 128.0)).length() < 1e-9,
            "{l:?}"
        );
        let (u, _) = cam.project(DVec3::new(2.0, 0.0, 0.5)).unwrap();
        assert!(
            (u - DVec2::new(128.0, 128.0 - 32.0)).length() < 1e-9,
            "{u:?}"
        );
        // Behind the camera: nothing.
        assert!(cam.project(DVec3::new(-1.0, 0.0, 0.0)).is_none());
    }
}
