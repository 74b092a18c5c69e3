//! The imagination world model: an offline stand-in for an image-to-video
//! model. It clones the simulator, plays a scripted demonstration of the
//! subtask in the clone and renders the frames. Only pixels leave it: the
//! adapter must read the motion from the frames.

use pa_core::embodiment::NamedCamera;
use pa_core::{Embodiment, Error, Result, Video, VideoJob, VideoRequest, WorldModel};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::demo::{demonstrate, DemoNoise};
use crate::render::{render, RenderOptions};
use crate::robot::{lock, play, SharedWorld};
use crate::scene::SceneState;
use crate::tasks::{scene_steps, step_for};
use crate::world::{SimWorld, STEP_S};

/// Frame rate of imagined videos (Wan 2.2 generates 16 frames per second).
pub const VIDEO_FPS: f64 = 16.0;

/// The simulated world model.
pub struct ImaginationWorldModel {
    world: SharedWorld,
    camera: NamedCamera,
    noise: DemoNoise,
    render_options: RenderOptions,
}

impl ImaginationWorldModel {
    /// A world model that imagines from `world`'s current state, seen by
    /// `camera`, with demonstrations as imperfect as `noise` says.
    pub fn new(world: SharedWorld, camera: NamedCamera, noise: DemoNoise) -> Self {
        Self {
            world,
            camera,
            noise,
            render_options: RenderOptions::default(),
        }
    }

    /// Draws its videos with `options` (without markers, for a learned
    /// keypoint detector).
    pub fn with_render_options(mut self, options: RenderOptions) -> Self {
        self.render_options = options;
        self
    }
}

impl WorldModel for ImaginationWorldModel {
    fn name(&self) -> String {
        format!("imagination (noise {})", self.noise.level)
    }

    fn generate(&mut self, request: &VideoRequest) -> Result<Video> {
        let present = self.present()?;
        self.imagine(&present, request)
    }

    /// Imagines the videos in parallel threads: each works on its own clone
    /// of the world.
    fn generate_batch(&mut self, requests: &[VideoRequest]) -> Vec<Result<Video>> {
        match self.present() {
            Ok(present) => self.imagine_all(&present, requests),
            Err(e) => requests
                .iter()
                .map(|_| Err(Error::WorldModel(e.to_string())))
                .collect(),
        }
    }

    /// Reads the world now, so the job imagines from this moment even if the
    /// robot moves while it runs.
    fn prepare(&mut self) -> VideoJob<'_> {
        let present = self.present();
        Box::new(move |requests| match present {
            Ok(present) => self.imagine_all(&present, &requests),
            Err(e) => requests
                .iter()
                .map(|_| Err(Error::WorldModel(e.to_string())))
                .collect(),
        })
    }
}

/// The world as the imagination model starts from it.
struct Present {
    embodiment: Embodiment,
    scene: SceneState,
}

impl ImaginationWorldModel {
    /// The simulator's state now.
    fn present(&self) -> Result<Present> {
        let w = lock(&self.world)?;
        Ok(Present {
            embodiment: w.embodiment().clone(),
            scene: w.snapshot(),
        })
    }

    fn imagine_all(&self, present: &Present, requests: &[VideoRequest]) -> Vec<Result<Video>> {
        pa_core::in_parallel(requests, |r| self.imagine(present, r))
            .into_iter()
            .map(|v| {
                v.unwrap_or_else(|| Err(Error::WorldModel("an imagination thread panicked".into())))
            })
            .collect()
    }

    /// One video of `request`'s subtask from `present`, or from the scene
    /// after the request's predicted trajectory when it has one.
    fn imagine(&self, present: &Present, request: &VideoRequest) -> Result<Video> {
        let subtask = &request.subtask;
        let step = step_for(subtask, &scene_steps(&present.scene)).ok_or_else(|| {
            Error::WorldModel(format!(
                "the imagination model cannot demonstrate \"{}\"",
                request.subtask.name
            ))
        })?;
        let embodiment = present.embodiment.clone();
        let scene = match &request.after {
            None => present.scene.clone(),
            Some(trajectory) => {
                let mut predicted = SimWorld::new(embodiment.clone(), present.scene.clone());
                play(&mut predicted, trajectory)?;
                predicted.snapshot()
            }
        };
        let mut rng = ChaCha8Rng::seed_from_u64(request.seed);
        let script = demonstrate(&embodiment, &scene, step, self.noise, &mut rng)
            .map_err(|e| Error::WorldModel(e.to_string()))?;
        let mut clone = SimWorld::new(embodiment, scene);
        let frame_count = (script.duration_s() * VIDEO_FPS).ceil() as usize + 1;
        let mut frames = Vec::with_capacity(frame_count);
        let mut t = 0.0;
        for k in 0..frame_count {
            let frame_t = k as f64 / VIDEO_FPS;
            while t + STEP_S / 2.0 < frame_t {
                clone.step(&script.command_at(t));
                t += STEP_S;
            }
            let scene = clone.snapshot();
            let camera = clone.embodiment().place_camera(&self.camera, &scene.joints);
            frames.push(render(
                clone.embodiment(),
                &scene,
                &camera,
                self.render_options,
            ));
        }
        Ok(Video {
            frames,
            fps: VIDEO_FPS,
        })
    }
}
