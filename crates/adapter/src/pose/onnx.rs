//! A YOLO-Pose model in ONNX as a [`KeypointDetector`], run by tract (pure
//! Rust, CPU): each frame letterboxed into the model's input as
//! Ultralytics' predictor does, the output decoded (and suppressed, unless
//! the model suppresses its own boxes) and mapped back to the frame.
//!
//! Every ONNX pose export Ultralytics makes loads: a fixed input or an open
//! one (`dynamic=True`: batch, height and width left as symbols; run at the
//! size it was exported and trained at, its metadata's `imgsz`, unless
//! [`PoseSettings::open_input_px`] gives another, with the stride's
//! padding, one plan per input size), outputs before suppression or after it (`nms=True`, and
//! end-to-end models such as YOLO26). The export's metadata (`kpt_shape`,
//! `names`, `end2end`, `args`, `stride`) says what the model finds; a model
//! whose keypoints are not the robot's is refused when it loads.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};

use pa_core::Image;
/// The runtime, for callers that build or inspect models (tests).
pub use tract_onnx;
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

use super::yolo::{
    decode, nms, robot_keypoints, ExportFacts, Letterbox, OpenSideFrom, OutputLayout, PoseHead,
};
use super::PoseSettings;
use crate::detector::{KeypointDetector, Keypoints};
use crate::AdapterError;

/// The stride assumed for an open input when the metadata does not say.
const DEFAULT_STRIDE_PX: u32 = 32;

/// A model made runnable for one input size, with its output's layout and
/// how its detections are thresholded and suppressed.
struct Plan {
    model: Arc<TypedRunnableModel>,
    head: PoseHead,
    score_threshold: f32,
    /// The IoU of the suppression applied here; `None` when the model's
    /// output is suppressed already.
    iou_threshold: Option<f32>,
}

/// The input's size: fixed by the file, or open.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum InputSize {
    /// Width, height, pixels.
    Fixed(u32, u32),
    /// Left as symbols by the export: run with its longer side at `side`
    /// (chosen as [`PoseSettings::open_side`] says, `from`), the other
    /// padded to the stride's multiple.
    Open {
        /// The model's largest stride, pixels.
        stride: u32,
        /// The longer side of the input, pixels.
        side: u32,
        /// Where `side` came from.
        from: OpenSideFrom,
    },
}

/// A loaded pose model.
pub struct OnnxPoseDetector {
    /// The parsed model, made runnable per input size.
    source: InferenceModel,
    input: InputSize,
    facts: ExportFacts,
    /// The graph suppresses with ONNX's NonMaxSuppression, which tract
    /// cannot run over a detection count it does not know: such a model is
    /// run up to the tensor its suppression starts from, and suppressed
    /// here as the graph would.
    suppresses_inside: bool,
    plans: Mutex<HashMap<(u32, u32), Arc<Plan>>>,
    keypoints: usize,
    settings: PoseSettings,
    path: PathBuf,
}

impl OnnxPoseDetector {
    /// Loads the model at `path`, which must find `keypoints` keypoints
    /// (the embodiment's count): its input is `[1 | batch, 3, H | height,
    /// W | width]`, its output one of an Ultralytics pose export's forms.
    /// The model is run once on a blank frame, so a fault shows now.
    pub fn load(
        path: &Path,
        keypoints: usize,
        settings: PoseSettings,
    ) -> Result<Self, AdapterError> {
        let bad = |e: TractError| AdapterError::Data(format!("{}: {e:#}", path.display()));
        // Value infos and output shapes in an export name the batch and the
        // image sides as symbols; tract infers them again from the input.
        let onnx = tract_onnx::onnx()
            .with_ignore_value_info(true)
            .with_ignore_output_shapes(true);
        let proto = onnx.proto_model_for_path(path).map_err(bad)?;
        let facts = ExportFacts::from_properties(
            proto
                .metadata_props
                .iter()
                .map(|p| (p.key.as_str(), p.value.as_str())),
        );
        // Refused before the graph is parsed: the metadata says enough.
        facts
            .check_keypoints(keypoints)
            .map_err(|e| AdapterError::Data(format!("{}: {e}", path.display())))?;
        let suppresses_inside = proto
            .graph
            .iter()
            .flat_map(|g| &g.node)
            .any(|n| n.op_type == "NonMaxSuppression");
        let source = onnx.model_for_proto_model(&proto).map_err(bad)?;
        let input = input_size(&source, &facts, &settings)
            .map_err(|e| AdapterError::Data(format!("{}: {e}", path.display())))?;
        let detector = Self {
            source,
            input,
            facts,
            suppresses_inside,
            plans: Mutex::new(HashMap::new()),
            keypoints,
            settings,
            path: path.to_path_buf(),
        };
        let (w, h) = match input {
            InputSize::Fixed(w, h) => (w, h),
            InputSize::Open { side, .. } => (side, side),
        };
        let blank = Image {
            width: w,
            height: h,
            rgb: vec![0; (w * h * 3) as usize],
        };
        detector
            .raw(&blank)
            .map_err(|e| AdapterError::Data(format!("{}: {e}", path.display())))?;
        Ok(detector)
    }

    /// The model's input size (width, height) for a frame of `frame` pixels.
    pub fn input_size_for(&self, frame: (u32, u32)) -> (u32, u32) {
        self.letterbox(frame).input
    }

    /// The model's fixed input size (width, height), pixels, or `None` when
    /// the export leaves it open.
    pub fn fixed_input_size(&self) -> Option<(u32, u32)> {
        match self.input {
            InputSize::Fixed(w, h) => Some((w, h)),
            InputSize::Open { .. } => None,
        }
    }

    /// For an open input, the longer side it is run at, pixels, and where
    /// that came from; `None` for a fixed input.
    pub fn open_side(&self) -> Option<(u32, OpenSideFrom)> {
        match self.input {
            InputSize::Fixed(..) => None,
            InputSize::Open { side, from, .. } => Some((side, from)),
        }
    }

    /// How the model's output is laid out (for an open input, at the
    /// square input of the side it is run at).
    pub fn head(&self) -> Result<PoseHead, AdapterError> {
        let size = match self.input {
            InputSize::Fixed(w, h) => (w, h),
            InputSize::Open { side, .. } => (side, side),
        };
        self.plan(size)
            .map(|p| p.head)
            .map_err(|e| AdapterError::Data(format!("{}: {e}", self.path.display())))
    }

    fn letterbox(&self, frame: (u32, u32)) -> Letterbox {
        match self.input {
            InputSize::Fixed(w, h) => Letterbox::fit(frame, (w, h), None),
            InputSize::Open { stride, side, .. } => {
                Letterbox::fit(frame, (side, side), Some(stride))
            }
        }
    }

    /// The model made runnable for an input of `size` (width, height).
    fn plan(&self, size: (u32, u32)) -> Result<Arc<Plan>, String> {
        let mut plans = self.plans.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(plan) = plans.get(&size) {
            return Ok(plan.clone());
        }
        let shape = [1, 3, size.1 as usize, size.0 as usize];
        let mut typed = self
            .source
            .clone()
            .with_input_fact(0, f32::fact(shape).into())
            .and_then(|m| m.into_typed())
            .map_err(|e| format!("{e:#}"))?;
        let mut score_threshold = self.settings.score_threshold;
        let mut iou_threshold = Some(self.settings.iou_threshold);
        let head = if self.suppresses_inside {
            let (outlet, head) = tensor_before_suppression(&typed, self.keypoints, &self.facts)?;
            typed
                .select_output_outlets(&[outlet])
                .map_err(|e| format!("{e:#}"))?;
            if let Some((conf, iou)) = self.facts.suppression {
                score_threshold = score_threshold.max(conf);
                iou_threshold = Some(iou);
            }
            head
        } else {
            let output = typed.output_fact(0).map_err(|e| format!("{e:#}"))?;
            let dims = concrete(&output.shape).ok_or_else(|| {
                format!(
                    "the output's shape {:?} is not known for an input of {shape:?}",
                    output.shape
                )
            })?;
            let head = PoseHead::of(&dims, self.keypoints, &self.facts)?;
            if head.layout == OutputLayout::EndToEnd {
                iou_threshold = None;
            }
            head
        };
        let model = typed
            .into_optimized()
            .and_then(|m| m.into_runnable())
            .map_err(|e| format!("{e:#}"))?;
        let plan = Arc::new(Plan {
            model,
            head,
            score_threshold,
            iou_threshold,
        });
        plans.insert(size, plan.clone());
        Ok(plan)
    }

    /// The decoded keypoints of `frame`.
    fn raw(&self, frame: &Image) -> Result<Keypoints, String> {
        let lb = self.letterbox((frame.width, frame.height));
        let plan = self.plan(lb.input)?;
        let (w, h) = (lb.input.0 as usize, lb.input.1 as usize);
        let input: Tensor = tract_ndarray::Array4::from_shape_vec((1, 3, h, w), lb.tensor(frame))
            .map_err(|e| e.to_string())?
            .into();
        let out = plan
            .model
            .run(tvec!(input.into()))
            .map_err(|e| format!("{e:#}"))?;
        let view = out[0]
            .to_plain_array_view::<f32>()
            .map_err(|e| e.to_string())?;
        let shape = view.shape().to_vec();
        let values: Vec<f32> = view.iter().copied().collect();
        let settings = PoseSettings {
            score_threshold: plan.score_threshold,
            ..self.settings
        };
        let found = decode(&values, &shape, &plan.head, &settings)?;
        let kept = match plan.iou_threshold {
            Some(iou) => nms(found, iou),
            None => found,
        };
        Ok(robot_keypoints(&kept, &lb, self.keypoints, &settings))
    }
}

/// A shape's dimensions where all are known numbers.
fn concrete(shape: &ShapeFact) -> Option<Vec<usize>> {
    shape
        .iter()
        .map(|d| d.to_i64().ok().and_then(|d| usize::try_from(d).ok()))
        .collect()
}

/// In a graph that suppresses its own detections, the tensor it suppresses:
/// the first `[1, 4 + classes + D K, anchors]` one (the pose head's output,
/// boxes as corners, as Ultralytics exports with `nms=True`).
fn tensor_before_suppression(
    model: &TypedModel,
    keypoints: usize,
    facts: &ExportFacts,
) -> Result<(OutletId, PoseHead), String> {
    let dims = facts.keypoint_shape.map_or(3, |(_, d)| d);
    let order = model.eval_order().map_err(|e| format!("{e:#}"))?;
    for node in order {
        for slot in 0..model.node(node).outputs.len() {
            let outlet = OutletId::new(node, slot);
            let Ok(fact) = model.outlet_fact(outlet) else {
                continue;
            };
            let Some([1, channels, anchors]) = concrete(&fact.shape)
                .as_deref()
                .map(|d| <[usize; 3]>::try_from(d).unwrap_or([0; 3]))
            else {
                continue;
            };
            let Some(classes) = channels.checked_sub(4 + dims * keypoints) else {
                continue;
            };
            let fits = classes >= 1 && facts.classes.is_none_or(|n| n == classes);
            if fits && anchors > channels {
                let layout = OutputLayout::Anchors {
                    classes,
                    channels_first: true,
                    corners: true,
                };
                return Ok((
                    outlet,
                    PoseHead {
                        layout,
                        keypoints,
                        keypoint_dims: dims,
                    },
                ));
            }
        }
    }
    Err(format!(
        "the model suppresses its detections inside, but no tensor of [1, 4 + classes + {}, anchors] feeds that",
        dims * keypoints
    ))
}

/// The input's size from the model's input fact: `[1, 3, H, W]` with
/// concrete sides, or open where a side is a symbol.
fn input_size(
    model: &InferenceModel,
    facts: &ExportFacts,
    settings: &PoseSettings,
) -> Result<InputSize, String> {
    let fact = model.input_fact(0).map_err(|e| format!("{e:#}"))?;
    let dims: Vec<Option<i64>> = fact
        .shape
        .dims()
        .map(|d| d.concretize().and_then(|d| d.as_i64()))
        .collect();
    input_size_of(&dims, facts, settings).ok_or_else(|| {
        format!(
            "a pose model's input is [1, 3, height, width]; this one is {:?}",
            fact.shape
        )
    })
}

/// The input's size from its dimensions (`None` where a symbol): fixed
/// where both sides are numbers (whatever the settings say), else open,
/// run at the side [`PoseSettings::open_side`] chooses; `None` when the
/// dimensions are not `[1, 3, H, W]`.
fn input_size_of(
    dims: &[Option<i64>],
    facts: &ExportFacts,
    settings: &PoseSettings,
) -> Option<InputSize> {
    match dims[..] {
        [batch, Some(3), Some(h), Some(w)] if batch.is_none_or(|b| b == 1) && h > 0 && w > 0 => {
            Some(InputSize::Fixed(w as u32, h as u32))
        }
        [batch, Some(3), _, _] if batch.is_none_or(|b| b == 1) => {
            let (side, from) = settings.open_side(facts);
            Some(InputSize::Open {
                stride: facts.stride.filter(|s| *s > 0).unwrap_or(DEFAULT_STRIDE_PX),
                side,
                from,
            })
        }
        _ => None,
    }
}

impl KeypointDetector for OnnxPoseDetector {
    fn detect(&self, image: &Image) -> pa_core::Result<Keypoints> {
        self.raw(image).map_err(|e| {
            pa_core::Error::Adapter(format!("pose model {}: {e}", self.path.display()))
        })
    }

    fn describe(&self) -> String {
        let input = match self.input {
            InputSize::Fixed(w, h) => format!("{w} x {h} input"),
            InputSize::Open { stride, side, from } => {
                let why = match from {
                    OpenSideFrom::Given => "as given",
                    OpenSideFrom::Export => "its export's imgsz",
                    OpenSideFrom::Default => "no imgsz in its metadata",
                };
                format!("open input run at {side} px ({why}), stride {stride}")
            }
        };
        format!(
            "ONNX pose model {} ({input}, {} keypoints)",
            self.path.display(),
            self.keypoints
        )
    }

    /// `pose model FILE at WxH px`: the file's name and the input a frame
    /// of `frame_px` is run at.
    fn describe_at(&self, frame_px: [u32; 2]) -> String {
        let name = self
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.path.display().to_string());
        let (w, h) = self.input_size_for((frame_px[0], frame_px[1]));
        format!("pose model {name} at {w}x{h} px")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exported_at(imgsz: &str) -> ExportFacts {
        ExportFacts::from_properties([("imgsz", imgsz), ("stride", "32")])
    }

    #[test]
    fn an_open_input_is_run_at_its_export_s_imgsz_and_a_given_size_wins() {
        let open = [None, Some(3), None, None];
        let facts = exported_at("[384, 384]");
        assert_eq!(
            input_size_of(&open, &facts, &PoseSettings::default()),
            Some(InputSize::Open {
                stride: 32,
                side: 384,
                from: OpenSideFrom::Export
            })
        );
        let given = PoseSettings {
            open_input_px: Some(640),
            ..PoseSettings::default()
        };
        assert_eq!(
            input_size_of(&open, &facts, &given),
            Some(InputSize::Open {
                stride: 32,
                side: 640,
                from: OpenSideFrom::Given
            })
        );
        // Without metadata: 640, and the default stride.
        assert_eq!(
            input_size_of(&open, &ExportFacts::default(), &PoseSettings::default()),
            Some(InputSize::Open {
                stride: DEFAULT_STRIDE_PX,
                side: 640,
                from: OpenSideFrom::Default
            })
        );
        // A batch of one with open sides is open too.
        assert!(matches!(
            input_size_of(&[Some(1), Some(3), None, None], &facts, &given),
            Some(InputSize::Open { side: 640, .. })
        ));
    }

    #[test]
    fn a_fixed_input_keeps_its_size_whatever_the_settings_and_metadata_say() {
        let given = PoseSettings {
            open_input_px: Some(640),
            ..PoseSettings::default()
        };
        let facts = exported_at("[384, 384]");
        let fixed = [Some(1), Some(3), Some(256), Some(320)];
        for settings in [PoseSettings::default(), given] {
            assert_eq!(
                input_size_of(&fixed, &facts, &settings),
                Some(InputSize::Fixed(320, 256))
            );
        }
        assert_eq!(
            input_size_of(&[Some(1), Some(1), None, None], &facts, &given),
            None,
            "one channel is no pose model's input"
        );
        assert_eq!(
            input_size_of(&[Some(2), Some(3), None, None], &facts, &given),
            None
        );
    }
}
