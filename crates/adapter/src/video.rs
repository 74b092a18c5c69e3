//! The adapter applied to a whole video: detect keypoints in every frame,
//! compute features, regress joints, time them by the frame rate.

use pa_core::{Adapter, AdapterOutput, Error, Result, Trajectory, Video};

use crate::detector::KeypointDetector;
use crate::features::features;
use crate::model::AdapterModel;
use crate::refine::JointRefiner;

/// A keypoint detector plus the trained model, and optionally the joints
/// refined by reprojection ([`crate::refine`]).
pub struct KeypointAdapter {
    detector: Box<dyn KeypointDetector>,
    model: AdapterModel,
    skeleton: Vec<pa_core::SkeletonEdge>,
    refiner: Option<JointRefiner>,
}

impl KeypointAdapter {
    /// An adapter for the embodiment `e` with its trained `model`.
    pub fn new(
        e: &pa_core::Embodiment,
        detector: impl KeypointDetector + 'static,
        model: AdapterModel,
    ) -> Result<Self> {
        Self::with_detector(e, Box::new(detector), model)
    }

    /// An adapter whose detector is chosen at run time (markers or a pose model).
    pub fn with_detector(
        e: &pa_core::Embodiment,
        detector: Box<dyn KeypointDetector>,
        model: AdapterModel,
    ) -> Result<Self> {
        if model.embodiment != e.name
            || model.joint_names != e.joint_names()
            || model.feature_names.len() != e.feature_count()
        {
            return Err(Error::Adapter(format!(
                "the model was trained for {} with {} features, not {} with {}",
                model.embodiment,
                model.feature_names.len(),
                e.name,
                e.feature_count()
            )));
        }
        Ok(Self {
            detector,
            model,
            skeleton: e.skeleton.clone(),
            refiner: None,
        })
    }

    /// The same adapter, each frame's joints refined by reprojection through
    /// `refiner`'s camera.
    pub fn refined_by(mut self, refiner: JointRefiner) -> Self {
        self.refiner = Some(refiner);
        self
    }
}

impl Adapter for KeypointAdapter {
    fn video_to_trajectory(&self, video: &Video) -> Result<AdapterOutput> {
        if video.frames.is_empty() || video.fps <= 0.0 {
            return Err(Error::Adapter(
                "the video has no frames or no frame rate".into(),
            ));
        }
        let keypoints_px = self.detector.detect_video(&video.frames)?;
        let positions = keypoints_px
            .iter()
            .map(|k| {
                let predicted = self.model.predict(&features(k, &self.skeleton));
                match &self.refiner {
                    Some(r) => r.refine(&predicted, k),
                    None => predicted,
                }
            })
            .collect();
        Ok(AdapterOutput {
            trajectory: Trajectory {
                joint_names: self.model.joint_names.clone(),
                times_s: (0..video.frames.len())
                    .map(|k| k as f64 / video.fps)
                    .collect(),
                positions,
            },
            keypoints_px,
        })
    }

    fn keypoint_source(&self, frame_px: [u32; 2]) -> Option<String> {
        Some(self.detector.describe_at(frame_px))
    }
}
